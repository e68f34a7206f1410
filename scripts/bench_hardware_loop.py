"""Benchmark the hardware loop's timing in real time, on simulated valves.

The whole loop of ``pcc-pin run`` (frames -> estimator -> controller (17) -> allocation ->
valves, plus stepping the simulated arm one period per tick) for ``examples/dry_run.toml``
with its backend replaced by simulated valves, at 1 kHz and at 100 Hz for ``--duration``
seconds each, as an ordinary process (``realtime_priority = 0``) and in real time
(:mod:`pcc_pin.hardware.realtime`: SCHED_FIFO, one core, locked memory, no gc, where
permitted: the table's title says what was granted). Prints the period's p50 / p99 / p99.9 /
max, the deadline misses, the compute time (tick start to the send returning) and tracking
RMS, and, as a baseline, the same scheduler (sleep, then spin to each deadline) running an
empty loop, both ways: what the machine itself allows.
The deadline watchdog is relaxed (``max_period`` 1 s, ``max_misses`` 10^6): this measures the
timing a loaded machine gives, where the defaults would stop the loop.

Usage: ``python scripts/bench_hardware_loop.py [--duration S] [--plant pcc|discretized]
[--rates 1000,100]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import tomllib

ROOT = Path(__file__).resolve().parents[1]
try:
    from pcc_pin.hardware.config import parse_config
    from pcc_pin.hardware.loop import wait_until
    from pcc_pin.hardware.realtime import PRIORITY, realtime_scheduling
    from pcc_pin.hardware.rig import run_hardware
except ModuleNotFoundError:  # run from a checkout without installing: use the repo root
    sys.path.insert(0, str(ROOT))
    from pcc_pin.hardware.config import parse_config
    from pcc_pin.hardware.loop import wait_until
    from pcc_pin.hardware.realtime import PRIORITY, realtime_scheduling
    from pcc_pin.hardware.rig import run_hardware


def empty_loop(rate: float, duration: float, spin: float = 3e-4) -> np.ndarray:
    """Periods [s] of the loop's scheduler with nothing to do."""
    period, n = 1.0 / rate, int(round(rate * duration))
    starts = np.zeros(n)
    deadline = time.perf_counter()
    for k in range(n):
        wait_until(deadline, spin)
        starts[k] = time.perf_counter()
        deadline += period
        now = time.perf_counter()
        if now > deadline:
            deadline += np.ceil((now - deadline) / period) * period
    return np.diff(starts)


def _row(name: str, per: np.ndarray, rate: float, misses: int, extra: str) -> str:
    q = np.percentile(per, [50, 99, 99.9]) * 1e3
    return (f"| {name} | {rate:g} | {per.size + 1} | {q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | "
            f"{1e3 * per.max():.3f} | {1e3 * per.std():.3f} | {misses} | {extra} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="seconds per run (3)")
    ap.add_argument("--plant", choices=("pcc", "discretized"), default="pcc")
    ap.add_argument("--rates", default="1000,100", help="comma-separated rates [Hz]")
    args = ap.parse_args(argv)
    raw = tomllib.loads((ROOT / "examples" / "dry_run.toml").read_text())
    raw["backend"] = {"kind": "simulated", "plant": args.plant}
    raw["frames"] = {"kind": "simulated"}
    rows, lines = [], []
    for rate in (float(r) for r in args.rates.split(",")):
        for name, priority in (("ordinary process", 0), ("real time", PRIORITY)):
            raw["loop"].update(rate_hz=rate, duration=args.duration, realtime=True,
                               max_period=1.0, max_misses=1_000_000,
                               realtime_priority=priority)
            log = run_hardware(parse_config(raw), say=lines.append)
            s, r = log.timing(), log.tracking_rms()
            print(log.timing_table(), file=sys.stderr)
            rows.append(_row(f"loop, {name}", log.period[1:], rate, s["misses"],
                             f"{s['skipped']} skipped; compute p99 {1e3 * s['compute_p99']:.3f} "
                             f"ms; tip RMS {1e3 * r['tip']:.2f} mm"))
    for rate in (float(r) for r in args.rates.split(",")):
        per = empty_loop(rate, args.duration)
        rows.append(_row("empty loop, ordinary process", per, rate,
                         int((per > 1.5 / rate).sum()), "misses: periods > 1.5 nominal"))
        with realtime_scheduling(True):
            per = empty_loop(rate, args.duration)
        rows.append(_row("empty loop, real time", per, rate, int((per > 1.5 / rate).sum()),
                         "misses: periods > 1.5 nominal"))
    print(f"\nhardware loop on the wall clock, simulated valves on a {args.plant} plant, "
          f"{args.duration:g} s per run (posture reference (24), paper arm); scheduling: "
          + "; ".join(sorted(set(lines))))
    print("| loop | rate [Hz] | ticks | period p50 [ms] | p99 [ms] | p99.9 [ms] | max [ms] "
          "| std [ms] | misses | |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
