"""Memory of the augmented robot's Pinocchio data per segment count, measured and estimated.

For each chart and n: the resident-size growth of ``pin.Data(model)`` in a fresh process
(``/proc/self/status``), the estimate ``pcc_pin.model.engine.data_bytes`` that ``SoftArm``
checks before building an arm, and the largest n this machine admits (the estimate within
``MEMORY_FRACTION`` of the memory available now). ``model.createData()`` (which the package
no longer uses) peaks at twice the Data: it builds one and copies it.
Usage: ``python scripts/bench_memory.py [--segments 1,8,16,32]`` (Linux).
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from pcc_pin.model.charts import get_chart
from pcc_pin.model.engine import MEMORY_FRACTION, available_memory, data_bytes

CHILD = """
import numpy as np, pinocchio as pin
from pcc_pin.model.charts import get_chart
def rss():
    with open('/proc/self/status') as f:
        return next(int(x.split()[1]) * 1024 for x in f if x.startswith('VmRSS'))
model = get_chart({chart!r}).build_model(np.full({n}, .1), np.full({n}, .1), np.eye(4))
r0 = rss()
d = pin.Data(model)
print(rss() - r0)
"""


def measured(chart: str, n: int) -> int:
    out = subprocess.run([sys.executable, "-c", CHILD.format(chart=chart, n=n)],
                         capture_output=True, text=True, check=True)
    return int(out.stdout)


def largest_admitted(chart: str, limit: float) -> int:
    c, n = get_chart(chart), 1
    while data_bytes(*c.model_size(n + 1)) <= limit:
        n += 1
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", default="1,8,16,32")
    args = parser.parse_args()
    mb = 2.0 ** 20
    print("| chart | n | nv | pin.Data measured (MB) | estimate (MB) |\n|---|---|---|---|---|")
    for chart in ("phi_theta", "theta_xy"):
        for n in (int(s) for s in args.segments.split(",")):
            nv, nj = get_chart(chart).model_size(n)
            print(f"| {chart} | {n} | {nv} | {measured(chart, n) / mb:.1f} | "
                  f"{data_bytes(nv, nj) / mb:.1f} |", flush=True)
    limit = MEMORY_FRACTION * available_memory()
    print(f"\nadmitted here ({MEMORY_FRACTION:.0%} of {available_memory() / 2 ** 30:.1f} GiB "
          f"available): up to n = {largest_admitted('phi_theta', limit)} (phi_theta), "
          f"{largest_admitted('theta_xy', limit)} (theta_xy)")


if __name__ == "__main__":
    main()
