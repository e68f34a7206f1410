"""Browser viewer (meshcat) of PCC soft arms: configurations, closed-loop replays, mounting.

- :class:`ArmViewer`: smooth tubes, segment frames, augmented rigid robot, tip target and
  trail; :meth:`ArmViewer.animate` replays a log; :meth:`ArmViewer.save_html` writes an
  offline page.
- :class:`HybridViewer`: the soft arm on a rigid robot's flange.
- :func:`view_configuration`, :func:`view_log`: what the command line calls (a log's contact
  record, with its obstacles, replayed beside it).
- :func:`draw_scene`, :func:`draw_contacts`: obstacles and contact-force arrows, live.
"""

from __future__ import annotations

from .app import view_configuration, view_log
from .arm_viewer import ArmViewer
from .html import external_references, save_static_html
from .hybrid import HybridViewer
from .logs import ReplayLog, as_replay_log
from .obstacles import draw_contacts, draw_scene

__all__ = [
    "ArmViewer",
    "HybridViewer",
    "ReplayLog",
    "as_replay_log",
    "draw_contacts",
    "draw_scene",
    "external_references",
    "save_static_html",
    "view_configuration",
    "view_log",
]
