"""Studies: every backend gives the serial figures bit for bit; killed workers lose no run;
runs that raise or hang are rows.

The Dask tests start a real ``LocalCluster`` (2 worker processes on loopback); timings on the
shared 2-core machine are printed with ``-s``.
"""

from __future__ import annotations

import csv
import logging
import os
import pickle
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from pcc_pin.errors import InputError
from pcc_pin.studies import ArmSpec, Perturbation, RunSpec, gain_grid, monte_carlo_specs, run_study
from pcc_pin.studies.grids import HANGING
from pcc_pin.studies.run import run_one

# wall-clock deadlines (servers, subprocesses, timers): make test runs these files alone
pytestmark = pytest.mark.wallclock

ARM = ArmSpec(n_segments=2, length=0.25, mass=0.25, stiffness=2.0, damping=0.5, base=HANGING)
ALLOWED_FAILURES = 1
BASE = RunSpec(arm=ARM, plant="pcc", reference="posture", duration=0.3, rate_hz=1000.0)
HERE = os.path.dirname(__file__)


def small_study() -> list[RunSpec]:
    """Six runs of 0.3 s: nominal, a Monte Carlo draw, a diverging gain, one that raises,
    the discretized plant with a wrong actuator gain, a theta_xy arm."""
    return [
        BASE,
        BASE.replace(perturbation=Perturbation(spread=0.2, initial_std=0.05), seed=12345),
        BASE.replace(kd_scale=5.0, label="kd x5: beyond the sampled loop's bound"),
        BASE.replace(arm=ARM.replace(length=(-0.25,)), label="raises"),
        BASE.replace(plant="discretized", reference="bend", perturbation=Perturbation(gain=0.8)),
        BASE.replace(arm=ARM.replace(coordinates="theta_xy"), reference="bend", seed=7),
    ]


@pytest.fixture(scope="module")
def serial():
    t0 = time.perf_counter()
    res = run_study(small_study(), progress=False)
    print(f"\nserial study of 6: {time.perf_counter() - t0:.2f} s")
    return res


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("distributed")
    import dask
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    # the scheduler reads allowed-failures when it starts: 1 (default 3) halves the worker
    # deaths a poison run costs (2 per round)
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        lc = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None, silence_logs=logging.CRITICAL)
    client = Client(lc)
    print(f"\nLocalCluster(2 processes) + Client up in {time.perf_counter() - t0:.2f} s")
    yield client
    client.close()
    lc.close()


def test_serial_figures_and_csv(serial, tmp_path):
    rows = serial.rows
    assert [r.status for r in rows] == ["ok", "ok", "diverged", "error", "ok", "ok"]
    assert [r.index for r in rows] == list(range(6))
    assert rows[0].stable and rows[0].tip_rms_mm < 1 and 0 < rows[0].peak_moment < 5
    # the draw comes from the seed: factors in [0.8, 1.2], the same on a rerun
    drawn = rows[1].k_factor + rows[1].beta_factor + rows[1].alpha_factor
    assert all(0.8 <= f <= 1.2 for f in drawn) and len(set(drawn)) == 6
    assert run_one(small_study()[1], 1).figures() == rows[1].figures()
    # the model's error costs tracking: the draw tracks worse than the exact model
    assert rows[1].tip_rms_mm > 10 * rows[0].tip_rms_mm
    assert rows[4].alpha_factor == (0.8, 0.8) and rows[4].stable
    # the linearised loop (independent of the simulation) says which gains diverge
    assert rows[0].stability_margin < 1 < rows[2].stability_margin
    assert rows[0].gain_margin > 1 > rows[2].gain_margin and not rows[2].stable
    assert rows[2].error.startswith("DivergenceError: closed loop diverged at t = ")
    assert rows[3].error.startswith("ParameterError: length must be > 0")
    assert [r.index for r in serial.failures] == [3]
    assert serial.counts() == {"ok": 4, "diverged": 1, "timeout": 0, "error": 1, "lost": 0,
                               "stable": 4}
    path = serial.to_csv(tmp_path / "study.csv")
    with path.open() as fh:
        read = list(csv.DictReader(fh))
    assert len(read) == 6 and float(read[0]["tip_rms_mm"]) == rows[0].tip_rms_mm
    assert read[3]["status"] == "error" and read[3]["error"] == rows[3].error
    assert read[2]["kd"] == ";".join(map(repr, rows[2].kd)) and read[2]["kd_scale"] == "5.0"
    assert read[4]["model_gain"] == "0.8" and read[5]["arm_coordinates"] == "theta_xy"


def test_processes_match_serial(serial):
    t0 = time.perf_counter()
    res = run_study(small_study(), workers=2, progress=False)
    print(f"\nprocess pool study of 6: {time.perf_counter() - t0:.2f} s")
    assert res.backend == "processes"
    assert res.figures() == serial.figures()
    assert len({r.pid for r in res}) == 2 and os.getpid() not in {r.pid for r in res}


def test_dask_matches_serial(serial, cluster):
    t0 = time.perf_counter()
    done = []
    res = run_study(small_study(), client=cluster, progress=done.append)
    print(f"\ndask study of 6: {time.perf_counter() - t0:.2f} s")
    assert res.backend == "dask"
    assert res.figures() == serial.figures()
    assert sorted(r.index for r in done) == list(range(6))  # progress over completed runs
    worker_pids = set(cluster.run(os.getpid).values())
    assert {r.pid for r in res} <= worker_pids and all(r.lost_workers == 0 for r in res)
    # the same by address (the study opens and closes its own client)
    addr = cluster.scheduler.address
    assert run_study(small_study()[:2], client=addr, progress=False).figures() == \
        serial.figures()[:2]


def test_dask_unreachable_scheduler_is_one_line():
    pytest.importorskip("distributed")
    from pcc_pin.studies._dask import connect

    t0 = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        connect("tcp://127.0.0.1:9", timeout=1.0)
    assert time.perf_counter() - t0 < 25  # the 1 s timeout, not dask's 30 s default


def test_dask_worker_sigkilled_mid_study(cluster):
    specs = monte_carlo_specs(BASE.replace(duration=2.0), n=6, spread=0.2, seed=3)
    pids = cluster.run(os.getpid)  # {worker address: pid}
    killed: dict[str, object] = {}

    def killer():  # once both workers run a task, kill one of them 0.2 s into it
        deadline = time.time() + 60
        while time.time() < deadline:
            proc = {a: ks for a, ks in cluster.processing().items() if ks}
            if len(proc) == 2:
                time.sleep(0.2)
                addr = sorted(proc)[0]
                killed.update(addr=addr, pid=pids[addr],
                              keys=list(cluster.processing().get(addr, ())))
                os.kill(pids[addr], signal.SIGKILL)
                return
            time.sleep(0.02)

    th = threading.Thread(target=killer, daemon=True)
    t0 = time.perf_counter()
    th.start()
    res = run_study(specs, client=cluster, progress=False)
    th.join()
    print(f"\ndask study of 6 x 2 s with a worker SIGKILLed: {time.perf_counter() - t0:.2f} s; "
          f"killed {killed.get('pid')} holding {killed.get('keys')}")
    assert killed and killed["keys"], "the kill did not land mid-study"
    assert len(res) == 6 and all(r.status == "ok" for r in res)  # every run accounted for
    assert killed["pid"] not in {r.pid for r in res}  # nothing came back from the dead one
    hit = sorted(int(k.rsplit("-", 1)[1]) for k in killed["keys"])
    assert all(res[i].lost_workers >= 1 for i in hit)
    # what was rerun elsewhere is what the serial run gives
    assert [res[i].figures() for i in hit] == [run_one(specs[i], i).figures() for i in hit]
    deadline = time.time() + 60  # the nanny restarts the worker
    while len(cluster.scheduler_info()["workers"]) < 2 and time.time() < deadline:
        time.sleep(0.1)
    assert len(cluster.scheduler_info()["workers"]) == 2


def test_dask_poison_run_is_a_lost_row(cluster):
    specs = [BASE, BASE.replace(reference="study_faults:kill_worker", label="poison"),
             BASE.replace(seed=1), BASE.replace(kp_scale=2.0)]
    t0 = time.perf_counter()
    res = run_study(specs, client=cluster, progress=False)
    print(f"\ndask study with a poison run: {time.perf_counter() - t0:.2f} s; "
          f"lost_workers {[r.lost_workers for r in res]}")
    assert [r.status for r in res] == ["ok", "lost", "ok", "ok"]
    assert res[1].error.startswith("KilledWorker: ") and "also when run alone" in res[1].error
    assert res[1].lost_workers == 2 * (ALLOWED_FAILURES + 1)  # KilledWorker, twice
    assert [r.figures() for r in res if r.ok] == [run_one(s, i).figures() for i, s in
                                                  enumerate(specs) if i != 1]
    assert [r.index for r in res.failures] == [1]


def test_dask_run_hanging_in_python_is_a_timeout_row(cluster):
    specs = [BASE.replace(reference="study_faults:spin", timeout=0.5), BASE]
    res = run_study(specs, client=cluster, progress=False)
    assert [r.status for r in res] == ["timeout", "ok"]
    assert res[0].error == "RunTimeout: wall-clock budget of 0.5 s exceeded"
    assert res[0].lost_workers == 0 and res[1].figures() == run_one(BASE).figures()


def test_process_worker_killed_once_is_rerun(tmp_path, monkeypatch, serial):
    monkeypatch.setenv("PCC_STUDIES_MARKER", str(tmp_path / "killed"))
    specs = small_study()
    specs[1] = specs[1].replace(reference="study_faults:kill_worker_once")  # = posture after
    t0 = time.perf_counter()
    res = run_study(specs, workers=2, progress=False)
    print(f"\nprocess pool, one worker SIGKILLed: {time.perf_counter() - t0:.2f} s")
    assert (tmp_path / "killed").exists()
    assert res.figures() == serial.figures()
    assert res[1].lost_workers == 1


def test_process_poison_run_is_a_lost_row():
    specs = [BASE, BASE.replace(reference="study_faults:kill_worker"), BASE.replace(seed=1)]
    t0 = time.perf_counter()
    res = run_study(specs, workers=2, progress=False, max_restarts=0)  # then one at a time
    print(f"\nprocess pool with a poison run: {time.perf_counter() - t0:.2f} s")
    assert [r.status for r in res] == ["ok", "lost", "ok"]
    assert res[1].error.startswith("BrokenProcessPool: ") and res[1].lost_workers == 2
    assert res[0].figures() == res[2].figures() == run_one(BASE, 0).figures()


def test_run_stuck_outside_python_ends_its_worker_and_is_lost():
    """A run blocked in one call (no bytecode runs: the soft budget cannot land) ends its
    pool worker at timeout + grace; the study completes and reports it."""
    specs = [BASE.replace(reference="study_faults:sleep", timeout=0.5), BASE]
    t0 = time.perf_counter()
    res = run_study(specs, workers=2, progress=False, max_restarts=0)
    wall = time.perf_counter() - t0
    print(f"\nprocess pool with a run stuck outside Python: {wall:.2f} s")
    assert [r.status for r in res] == ["lost", "ok"]
    assert "its budget is 0.5 s" in res[0].error and res[0].lost_workers == 2
    assert wall < 600  # not the hour the call would block (a loaded machine: minutes)


def test_soft_budget_serial():
    """The budget stops a slow loop (figures so far) and a Python-level hang, and does not
    fire after the run ended."""
    res = run_study([BASE.replace(duration=60.0, timeout=0.4),
                     BASE.replace(reference="study_faults:spin", timeout=0.3),
                     BASE.replace(timeout=30.0)], progress=False)
    slow, spin, fine = res.rows
    assert slow.status == "timeout" and 0 < slow.t_end < 60 and slow.peak_moment > 0
    assert slow.error.startswith("RunTimeout: wall-clock budget of 0.4 s exceeded at t = ")
    # stopped by the budget (never before it), long before the end: on the simulated clock
    # (t_end above), and, for the hang, well short of the minute a loaded machine may take
    assert slow.wall_time > 0.3 and spin.status == "timeout" and 0.25 < spin.wall_time < 60
    assert fine.figures() == run_one(BASE).figures()
    assert [r.index for r in res.failures] == [0, 1]
    time.sleep(0.5)  # a stale timer would raise here


def test_without_dask_serial_and_processes_work(serial):
    """Import blocked for dask/distributed: the package imports, serial and processes run,
    and a client asks for the extra."""
    code = r"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('dask', 'distributed'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
import pcc_pin.studies as st
from test_studies import small_study
s = st.run_study(small_study()[:2], progress=False)
p = st.run_study(small_study()[:2], workers=2, progress=False)
assert s.figures() == p.figures(), 'differ'
assert not [m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')]
try:
    st.run_study(small_study()[:1], client='tcp://127.0.0.1:1', progress=False)
except ImportError as exc:
    print('client without dask:', exc)
print(repr(s.figures()))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=180, cwd=HERE)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "pcc-pin[cluster]" in out.stdout
    assert out.stdout.strip().splitlines()[-1] == repr(serial.figures()[:2])


def test_grids_and_specs():
    g = gain_grid(BASE, [0.5, 1.0], [1.0, 2.0, 4.0])
    assert [(s.kp_scale, s.kd_scale) for s in g] == [(0.5, 1), (0.5, 2), (0.5, 4),
                                                     (1, 1), (1, 2), (1, 4)]
    mc = monte_carlo_specs(BASE, 4, 0.2, seed=9)
    assert len({s.seed for s in mc}) == 4 and mc == monte_carlo_specs(BASE, 4, 0.2, seed=9)
    assert monte_carlo_specs(BASE, 2, 0.2, seed=9) == mc[:2]  # a prefix of a longer study
    assert pickle.loads(pickle.dumps(mc)) == mc
    assert hash(mc[0]) == hash(pickle.loads(pickle.dumps(mc[0])))
    assert len(pickle.dumps(BASE)) < 2000
    assert np.array(BASE.arm.base).reshape(4, 4)[2, 2] == -1


@pytest.mark.parametrize("bad, match", [
    (dict(plant="rigid"), "plant must be one of"), (dict(reference="circle"), "reference"),
    (dict(seed=-1), "seed"), (dict(arm="arm"), "ArmSpec"), (dict(duration=0), "duration"),
    (dict(timeout=-1.0), "timeout"), (dict(kp_scale=float("nan")), "kp_scale")])
def test_spec_checks(bad, match):
    with pytest.raises(InputError, match=match):
        BASE.replace(**bad)


def test_spec_checks_more():
    with pytest.raises(InputError, match="spread"):
        Perturbation(spread=1.5)
    with pytest.raises(InputError, match="stiffness must be 1 or n_segments = 2"):
        ARM.replace(stiffness=(1.0, 2.0, 3.0))
    with pytest.raises(InputError, match=r"specs\[1\]"):
        run_study([BASE, "x"], progress=False)
    with pytest.raises(InputError, match="workers"):
        run_study([BASE], workers=-2, progress=False)
