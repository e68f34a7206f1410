"""Entry points for the command line: show a configuration or replay a log, live or as a page."""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

import numpy as np

from ..sim.contact_log import ContactRecord
from ..validation import output_file
from .arm_viewer import ArmViewer
from .logs import ArmLike, as_replay_log


def _serve(viewer: ArmViewer, block: bool) -> ArmViewer | None:
    """Print the viewer URL; with ``block``, keep serving until Ctrl-C, then stop the server."""
    if not block:
        print(f"viewer at {viewer.url}", flush=True)
        return viewer
    # SIGTERM / SIGHUP (a kill, a closed terminal) stop it as Ctrl-C does: the meshcat server
    # is a child process, which a signal to this process alone would leave running
    caught: list[int] = []

    def stop(signum: int, _frame: object) -> None:
        caught.append(signum)
        raise KeyboardInterrupt

    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGHUP)} if main \
        else {}
    try:
        print(f"viewer at {viewer.url}; press Ctrl-C to stop", flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("viewer stopped", flush=True)
    finally:
        viewer.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    if caught:
        raise SystemExit(128 + caught[0])  # as a shell reports the signal
    return None


def view_configuration(
    arm: ArmLike,
    q: object,
    *,
    block: bool = True,
    out_html: str | Path | None = None,
    **viewer_options: object,
) -> Path | ArmViewer | None:
    """Show ``arm`` at ``q`` in the browser viewer.

    With ``out_html`` the offline page is written there, the server is stopped and the page's
    path returned. Otherwise the URL is printed; ``block=True`` then serves until Ctrl-C (and
    says so) and returns None, ``block=False`` returns the live :class:`ArmViewer`.
    ``viewer_options`` go to :class:`ArmViewer` (e.g. ``show_augmented=True``).
    """
    if out_html is not None:
        output_file(out_html, "out_html")  # before the server starts
    viewer = ArmViewer(arm, **viewer_options)  # type: ignore[arg-type]
    try:
        viewer.display(q)
        viewer.frame_camera()
    except BaseException:
        viewer.close()
        raise
    return _finish(viewer, out_html, block)


def view_log(
    log_or_path: object,
    arm: ArmLike,
    *,
    out_html: str | Path | None = None,
    block: bool = True,
    fps: float = 30.0,
    speed: float = 1.0,
    contacts: object = None,
    **viewer_options: object,
) -> Path | ArmViewer | None:
    """Replay a closed-loop log (object or ``.npz`` path) of ``arm``: actual solid, desired
    translucent, tip target and paths; same ``out_html`` / ``block`` contract as
    :func:`view_configuration`. The log is checked before any server starts.

    ``contacts``: the run's contact record, drawn with its obstacles (the arrays of
    ``ContactRecord.load``, a ``*.contacts.npz`` path, or a log's path: then the record kept
    beside it, ``ContactRecord.find``, if there is one)."""
    log = as_replay_log(log_or_path, arm)
    if isinstance(contacts, (str, Path)):
        found = ContactRecord.find(contacts)
        contacts = None if found is None else ContactRecord.load(found)
    if out_html is not None:
        output_file(out_html, "out_html")
    viewer = ArmViewer(arm, **viewer_options)  # type: ignore[arg-type]
    try:
        viewer.animate(log, fps=fps, speed=speed, contacts=contacts)  # type: ignore[arg-type]
        P = viewer.placement
        path_points = np.concatenate(
            [log.tip, log.tip_des, np.asarray(arm.base, dtype=float)[None, :3, 3]]
        )
        viewer.frame_camera(extra_points=path_points @ P[:3, :3].T + P[:3, 3])
    except BaseException:
        viewer.close()
        raise
    return _finish(viewer, out_html, block)


def _finish(viewer: ArmViewer, out_html: str | Path | None, block: bool) -> Path | ArmViewer | None:
    """Write the offline page and stop the server, or serve (see :func:`view_configuration`)."""
    if out_html is None:
        return _serve(viewer, block)
    try:
        path = viewer.save_html(out_html)
        print(f"wrote {path}", flush=True)
        return path
    finally:
        viewer.close()
