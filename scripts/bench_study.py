"""Wall time of one study: serial vs N local processes vs an N-worker Dask LocalCluster.

    python scripts/bench_study.py [--runs 8] [--duration 10] [--workers 2]
                                  [--scheduler tcp://host:8786] [--skip-serial]

The runs take a few seconds each (the katzschmann2019-sim arm, 4 x 0.25 m hanging, on its
PCCPlant, tracking the lemniscate (22) with the model's k, beta, alpha off by up to 20 %), so
start-up is small against the work. The machine may be shared: the load average is printed
before and after each backend, and "cores obtained" is the runs' CPU time over the study's
wall time, what the machine gave the study (<= 1 serial, <= N with N workers): the speed-up
can only be as good as that. The figures must agree bit for bit across backends.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from collections.abc import Callable

from pcc_pin import load_arm
from pcc_pin.studies import ArmSpec, RunSpec, monte_carlo_specs, run_study


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.2f} (5 min {five:.2f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", help="a Dask scheduler address instead of a LocalCluster")
    ap.add_argument("--skip-serial", action="store_true")
    args = ap.parse_args()

    arm = ArmSpec.from_arm(load_arm("katzschmann2019-sim", coordinates="theta_xy"))
    base = RunSpec(arm=arm, reference="lemniscate", duration=args.duration)
    specs = monte_carlo_specs(base, args.runs, spread=0.2, seed=2024)
    print(f"{args.runs} runs of {args.duration:g} s simulated (4-segment PCCPlant, lemniscate, "
          f"1 kHz); {os.cpu_count()} cores, {len(os.sched_getaffinity(0))} usable; load "
          f"average {_load()}")
    times: dict[str, float] = {}
    figs: dict[str, list[tuple]] = {}

    def timed(name: str, **kw: object) -> None:
        before = _load()
        t0 = time.perf_counter()
        res = run_study(specs, progress=False, **kw)  # type: ignore[arg-type]
        times[name] = wall = time.perf_counter() - t0
        figs[name] = res.figures()
        per = sum(r.wall_time for r in res) / len(res)
        cpu = sum(r.cpu_time for r in res)
        print(f"  {name:<26} {wall:7.2f} s  mean run {per:5.2f} s wall; run CPU {cpu:6.1f} s, "
              f"cores obtained {cpu / wall:.2f}; {res.counts()['ok']} ok; load {before} -> "
              f"{_load()}", flush=True)

    if not args.skip_serial:
        timed("serial")
    timed(f"processes x{args.workers}", workers=args.workers)
    try:
        _dask(args, timed)
    except ImportError:
        print("  dask skipped: dask.distributed is not installed (pip install "
              "'pcc-pin[cluster]')")
    ref = next(iter(figs.values()))
    print("figures identical across backends:", all(f == ref for f in figs.values()))
    if "serial" in times:
        for name, t in times.items():
            if name != "serial":
                print(f"  speed-up {name}: {times['serial'] / t:.2f}x")
    print(f"load average after: {_load()}")


def _dask(args: argparse.Namespace, timed: Callable[..., None]) -> None:
    """The same study on a LocalCluster of ``args.workers`` processes (or ``--scheduler``),
    twice: workers cold (first import of pcc_pin there), then warm."""
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    if args.scheduler:
        client, cluster = Client(args.scheduler), None
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    print(f"  (cluster start-up {time.perf_counter() - t0:.2f} s, not counted below)")
    try:
        n = len(client.scheduler_info()["workers"])
        timed(f"dask x{n} (cold workers)", client=client)
        timed(f"dask x{n} (warm workers)", client=client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


if __name__ == "__main__":  # required: the process pool spawns (re-imports this module)
    main()
