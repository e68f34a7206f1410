"""Benchmark the hardware loop's timing in real time, on simulated valves.

The whole loop of ``pcc-pin run`` (frames -> estimator -> controller (17) -> allocation ->
valves, plus stepping the simulated arm one period per tick) for ``examples/dry_run.toml``
with its backend replaced by simulated valves, at 1 kHz and at 100 Hz for ``--duration``
seconds each. Prints the median and 99th-percentile period, the compute time (tick start to
the send returning), deadline misses and tracking RMS, and, as a baseline, the same scheduler
(sleep, then spin to each deadline) running an empty loop: what the machine itself allows.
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
    from pcc_pin.hardware.rig import run_hardware
except ModuleNotFoundError:  # run from a checkout without installing: use the repo root
    sys.path.insert(0, str(ROOT))
    from pcc_pin.hardware.config import parse_config
    from pcc_pin.hardware.loop import wait_until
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="seconds per rate (3)")
    ap.add_argument("--plant", choices=("pcc", "discretized"), default="pcc")
    ap.add_argument("--rates", default="1000,100", help="comma-separated rates [Hz]")
    args = ap.parse_args(argv)
    raw = tomllib.loads((ROOT / "examples" / "dry_run.toml").read_text())
    raw["backend"] = {"kind": "simulated", "plant": args.plant}
    raw["frames"] = {"kind": "simulated"}
    rows = []
    for rate in (float(r) for r in args.rates.split(",")):
        raw["loop"].update(rate_hz=rate, duration=args.duration, realtime=True, max_period=1.0,
                           max_misses=1_000_000)
        log = run_hardware(parse_config(raw))
        s, r = log.timing(), log.tracking_rms()
        rows.append((rate, s, r))
        print(log.timing_table(), file=sys.stderr)
    print(f"\nhardware loop, real time, simulated valves on a {args.plant} plant, "
          f"{args.duration:g} s per rate (posture reference (24), paper arm)")
    print("| rate [Hz] | ticks | period median [ms] | period p99 [ms] | period max [ms] "
          "| jitter std [ms] | compute median [ms] | compute p99 [ms] | misses | skipped "
          "| tip RMS [mm] |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for rate, s, r in rows:
        print(f"| {rate:g} | {s['ticks']} | {1e3 * s['period_median']:.3f} | "
              f"{1e3 * s['period_p99']:.3f} | {1e3 * s['period_max']:.3f} | "
              f"{1e3 * s['jitter']:.3f} | {1e3 * s['compute_median']:.3f} | "
              f"{1e3 * s['compute_p99']:.3f} | {s['misses']} | {s['skipped']} | "
              f"{1e3 * r['tip']:.2f} |")
    for rate, _, _ in rows:
        per = empty_loop(rate, args.duration)
        late = int((per > 1.5 / rate).sum())
        print(f"| {rate:g} (empty loop) | {per.size + 1} | {1e3 * np.median(per):.3f} | "
              f"{1e3 * np.percentile(per, 99):.3f} | {1e3 * per.max():.3f} | "
              f"{1e3 * per.std():.3f} | - | - | {late} (> 1.5 periods) | - | - |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
