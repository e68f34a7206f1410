"""The Dask backend (needs the ``[cluster]`` extra: ``dask[distributed]``).

Facts this relies on (distributed's scheduler, checked against 2026.11 and by the tests):
- A worker process that dies without a clean shutdown (SIGKILL, OOM kill, segfault) is
  removed by the scheduler (its comm closes; a silent one after ``worker-ttl``); every task
  in its ``processing`` set, running *or queued on it*, gets ``suspicious += 1`` and is
  rescheduled on the remaining workers: nothing to do on the client. A nanny restarts the
  worker process (``LocalCluster``; a batch job is not restarted unless adaptive).
- A task held by more than ``distributed.scheduler.allowed-failures`` (default 3) dying
  workers errs with ``KilledWorker``; ``retries=`` does not apply to it (retries count
  exceptions raised by the task, which :func:`run_one` never lets out). The setting is read
  when the scheduler starts (set it in the scheduler's config, not per submit).
- With no worker left, tasks wait (``distributed.scheduler.no-workers-timeout``, default
  none, bounds that).
- A dying worker marks every task it holds, so a poison run (one that kills its worker
  every time) can push a neighbour that shared its workers past the limit too.
- A finished task whose future is still held keeps its result in its worker's memory; if
  that worker dies, the scheduler *recomputes* it ("lost-computed-tasks"). Holding every
  future to the end would rerun, after a late kill, everything that worker ever finished.
So the study submits each spec once under its own key, collects with ``as_completed``,
drops each future once its result is in (after reading, in batches, how many worker deaths
the run was caught in: ``TaskState.suspicious``), and
runs each erred or cancelled one once more, alone (nothing else in flight): one that comes
back is a row like the others, one that dies again is a ``"lost"`` row with its error line.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Sequence
from typing import Any

from .run import RunResult, error_line, run_one
from .spec import RunSpec
from .study import _Progress, lost_hint

#: Seconds to wait for a scheduler given by address.
CONNECT_TIMEOUT = 10.0


def run_on_worker(spec: RunSpec, index: int) -> RunResult:
    """The task: :func:`run_one`, with the hard budget armed where the worker runs one task
    at a time (one thread: ``faulthandler``'s timer is the process's)."""
    try:
        from distributed import get_worker

        single = get_worker().state.nthreads == 1
    except Exception:  # not on a worker (a client-side test) or another API
        single = False
    return run_one(spec, index, worker=single)


def run_dask(specs: Sequence[RunSpec], client: Any, bar: _Progress) -> list[RunResult]:
    """Run ``specs`` on ``client`` (a ``Client`` or a scheduler address)."""
    try:
        from distributed import CancelledError, Client, as_completed, wait
    except ImportError as exc:
        raise ImportError(f"run_study(client=...) needs dask.distributed ({exc}): "
                          "pip install 'pcc-pin[cluster]'") from exc

    own = not isinstance(client, Client)
    cl: Client = connect(client) if own else client  # type: ignore[assignment]
    try:
        token = uuid.uuid4().hex[:8]
        keys = [f"pcc-study-{token}-{i}" for i in range(len(specs))]
        futures = [cl.submit(run_on_worker, s, i, key=k, pure=False)
                   for i, (s, k) in enumerate(zip(specs, keys))]
        index = {f.key: i for i, f in enumerate(futures)}
        rows: dict[int, RunResult] = {}
        deaths: dict[str, int] = {}
        held: list = []  # finished futures whose death counts are not read yet
        flushed = time.monotonic()
        ac = as_completed(futures, with_results=True, raise_errors=False)
        del futures  # a finished run's result must not stay pinned on a worker (see above)
        for fut, res in ac:
            i = index[fut.key]
            rows[i] = _row(i, res)
            if rows[i].status != "lost":
                bar.done(rows[i])
            held.append(fut)
            del fut
            if len(held) >= 64 or time.monotonic() - flushed > 2.0:
                deaths.update(_suspicious(cl, [f.key for f in held]))
                held.clear()
                flushed = time.monotonic()
        deaths.update(_suspicious(cl, [f.key for f in held]))
        held.clear()
        out = [rows[i].replace(lost_workers=deaths.get(k, 0)) for i, k in enumerate(keys)]
        for i, row in enumerate(out):  # suspects once more, alone: only a poison run dies alone
            if row.status == "lost":
                key = f"{keys[i]}-alone"
                fut = cl.submit(run_on_worker, specs[i], i, key=key, pure=False)
                wait([fut])
                res = fut.result() if fut.status == "finished" else (
                    (None, fut.exception()) if fut.status == "error" else CancelledError(key))
                again = _row(i, res)
                n = row.lost_workers + _suspicious(cl, [key]).get(key, 0)
                if again.status == "lost":
                    again = again.replace(error=f"{again.error} (also when run alone)"
                                                + lost_hint(specs[i]))
                out[i] = again.replace(lost_workers=n)
                del fut
                bar.done(out[i])
        return out
    finally:
        if own:
            cl.close()


def connect(address: str, timeout: float | None = None) -> Any:
    """A ``Client`` of the scheduler at ``address``, or an ``InputError`` in one line, within
    ``timeout`` [s] (default :data:`CONNECT_TIMEOUT`)."""
    from distributed import Client

    from ..errors import InputError

    timeout = CONNECT_TIMEOUT if timeout is None else timeout

    if not isinstance(address, str):
        raise InputError(f"client must be a dask.distributed.Client or a scheduler address "
                         f"such as 'tcp://host:8786', got {type(address).__name__}")
    try:
        return Client(address, timeout=timeout)
    except Exception as exc:  # refused, timed out, bad address, or not a Dask scheduler there
        # (a peer that answers something else can make distributed raise anything, such
        # as a MemoryError from a garbage frame length)
        raise InputError(f"cannot reach the Dask scheduler at {address!r} within "
                         f"{timeout:g} s: {error_line(exc)}") from exc


def _row(i: int, res: object) -> RunResult:
    """The row of a finished future's result (``as_completed(..., raise_errors=False)``)."""
    if isinstance(res, RunResult):
        return res
    exc = res[1] if isinstance(res, tuple) else res  # (type, exc, tb) of an erred future
    return RunResult(index=i, status="lost", error=error_line(exc))  # type: ignore[arg-type]


def _suspicious(client: Any, keys: list[str]) -> dict[str, int]:
    """Worker deaths per task, from the scheduler (best effort: {} if it cannot say)."""
    def probe(dask_scheduler: Any, keys: list[str] = keys) -> dict[str, int]:  # on the scheduler
        return {k: dask_scheduler.tasks[k].suspicious for k in keys if k in dask_scheduler.tasks}

    try:
        return client.run_on_scheduler(probe)
    except Exception:
        return {}
