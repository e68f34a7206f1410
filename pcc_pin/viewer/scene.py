"""Small meshcat helpers shared by the viewers: meshes with normals, colours, camera, background."""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Sequence

import meshcat
import meshcat.geometry as mg
import numpy as np

from ..errors import InputError
from .tube import Mesh

RGB = tuple[float, float, float]

#: Saturated colours with well separated hues (red, blue, green, orange, purple, teal), so
#: each segment stays recognisable under the viewer's lighting and in a screenshot.
PALETTE: tuple[RGB, ...] = (
    (0.86, 0.08, 0.08),
    (0.10, 0.42, 0.90),
    (0.10, 0.70, 0.18),
    (0.98, 0.55, 0.02),
    (0.55, 0.20, 0.85),
    (0.00, 0.65, 0.65),
)
TARGET_COLOR: RGB = (0.92, 0.10, 0.78)
DARK: RGB = (0.12, 0.12, 0.12)


def hex_color(rgb: Sequence[float]) -> int:
    """``(r, g, b)`` in [0, 1] -> ``0xRRGGBB`` as meshcat materials want it."""
    r, g, b = (int(round(255 * min(1.0, max(0.0, float(c))))) for c in rgb)
    return (r << 16) | (g << 8) | b


def parse_colors(colors: Sequence[object] | None, n: int) -> list[RGB]:
    """``n`` RGB triples from ``colors`` (triples in [0, 1] or ``0xRRGGBB`` ints), else the
    palette."""
    if colors is None:
        return [PALETTE[i % len(PALETTE)] for i in range(n)]
    out: list[RGB] = []
    for c in colors:
        if isinstance(c, (int, np.integer)) and not isinstance(c, bool):
            v = int(c)
            out.append(((v >> 16 & 255) / 255, (v >> 8 & 255) / 255, (v & 255) / 255))
            continue
        arr = np.asarray(c, dtype=float) if not isinstance(c, str) else np.zeros(0)
        if arr.shape != (3,) or not np.all((arr >= 0) & (arr <= 1)):
            raise InputError(f"colors must hold RGB triples in [0, 1] or 0xRRGGBB ints, got {c!r}")
        out.append((float(arr[0]), float(arr[1]), float(arr[2])))
    if len(out) < n:
        raise InputError(f"colors must give one colour per segment ({n}), got {len(out)}")
    return out[:n]


class NormalMeshGeometry(mg.TriangularMeshGeometry):
    """A triangle mesh that also sends its vertex normals (the viewer then keeps them)."""

    __slots__ = ["normals"]

    def __init__(self, mesh: Mesh) -> None:
        super().__init__(mesh.vertices, mesh.faces)
        self.normals = np.asarray(mesh.normals, dtype=np.float32)

    def lower(self, object_data: object) -> dict:
        data = super().lower(object_data)
        data["data"]["attributes"]["normal"] = mg.pack_numpy_array(self.normals.T)
        return data


def material(
    rgb: Sequence[float], opacity: float = 1.0, *, flat: bool = False, depth_write: bool = True
) -> mg.GenericMaterial:
    """Phong (lit) or basic (flat, exact colour) material; translucent when ``opacity < 1``.

    Translucent surfaces draw their front faces only and (with ``depth_write=False``) do not
    hide what lies behind them: a glassy shell rather than a sorted mess of inner faces.
    """
    cls = mg.MeshBasicMaterial if flat else mg.MeshPhongMaterial
    extra = {} if depth_write else {"depthWrite": False}
    side = 2 if opacity >= 1.0 else 0  # three.js DoubleSide / FrontSide
    return cls(color=hex_color(rgb), opacity=opacity, side=side, **extra)


def line_segments(points: np.ndarray, rgb: Sequence[float]) -> mg.LineSegments:
    """Line pieces between consecutive pairs of ``points`` (2M, 3) [m]."""
    return mg.LineSegments(
        mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
        mg.LineBasicMaterial(color=hex_color(rgb)),
    )


def polyline(points: np.ndarray, rgb: Sequence[float]) -> mg.Line:
    """One connected line through ``points`` (M, 3) [m]."""
    return mg.Line(
        mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
        mg.LineBasicMaterial(color=hex_color(rgb)),
    )


def start_visualizer() -> meshcat.Visualizer:
    """A new meshcat server (zmq + local web server, no internet), its banner silenced."""
    with contextlib.redirect_stdout(io.StringIO()):
        return meshcat.Visualizer()


def stop_visualizer(vis: meshcat.Visualizer) -> None:
    """Stop the server process ``vis`` started (meshcat 0.3's own ``close`` is broken)."""
    proc = getattr(vis.window, "server_proc", None)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()
    with contextlib.suppress(Exception):
        vis.window.zmq_socket.close(linger=0)


def set_background(
    vis: meshcat.Visualizer, top: RGB = (1.0, 1.0, 1.0), bottom: RGB = (0.86, 0.88, 0.92)
) -> None:
    """Light gradient background; hide meshcat's 0.5 m world axes (we draw our own triads)."""
    vis["/Background"].set_property("top_color", list(top))
    vis["/Background"].set_property("bottom_color", list(bottom))
    vis["/Axes"].set_property("visible", False)
    # meshcat's grid has 0.5 m cells: coarser than a whole soft arm, so only its far lines
    # would show, as a grey band at the horizon. Viewers draw a grid sized to their scene.
    vis["/Grid"].set_property("visible", False)


def nice_step(span: float, lines: int = 10) -> float:
    """A 1-2-5 x 10^k step close to ``span / lines``."""
    raw = span / lines
    k = math.floor(math.log10(raw))
    return min((m * 10.0**k for m in (1.0, 2.0, 5.0, 10.0)), key=lambda v: abs(v - raw))


def draw_grid(
    vis: meshcat.Visualizer, half_extent: float, path: str = "/meshcat/floor_grid"
) -> None:
    """Light floor grid in the world plane z = 0, ``2 half_extent`` [m] wide, 1-2-5 spacing."""
    step = nice_step(2.0 * half_extent, 16)
    n = int(math.ceil(half_extent / step))
    ticks = step * np.arange(-n, n + 1)
    e = step * n
    pts = []
    for c in ticks:
        pts += [(c, -e, 0.0), (c, e, 0.0), (-e, c, 0.0), (e, c, 0.0)]
    vis[path].set_object(line_segments(np.array(pts), (0.78, 0.80, 0.84)))


def set_camera(vis: meshcat.Visualizer, eye: Sequence[float], target: Sequence[float]) -> None:
    """Look from ``eye`` at ``target`` (world, z up, [m]).

    meshcat 0.3's orbit camera always orbits (and looks at) the world origin: its position is
    set in ``/Cameras/default/rotated`` = ``Rx(pi/2)`` (y up), where a world offset ``d`` reads
    ``(d_x, d_z, -d_y)``, and there is no command to move the orbit target. So the drawn
    content (``/meshcat``, i.e. everything the viewers draw, and ``/Grid``) is shifted by
    ``-target`` instead; coordinates reported by the viewers are those before this shift.
    """
    target = np.asarray(target, dtype=float)
    d = np.asarray(eye, dtype=float) - target
    shift = np.eye(4)
    shift[:3, 3] = -target
    vis["/meshcat"].set_transform(shift)
    vis["/Grid"].set_transform(shift)
    vis["/Cameras/default"].set_transform(np.eye(4))
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(d[0]), float(d[2]), float(-d[1])]
    )


def auto_camera(
    points: np.ndarray,
    azimuth: float = 35.0,
    elevation: float = 20.0,
    fov: float = 75.0,
    aspect: float = 4.0 / 3.0,
    fill: float = 0.8,
) -> tuple[np.ndarray, np.ndarray]:
    """Eye and target [m] that frame ``points`` (M, 3).

    The camera looks at the points' bounding-box centre ``c`` from the direction ``u`` given
    by ``azimuth``/``elevation`` [deg]. A point at offset ``o`` from ``c`` projects to
    ``(o . right, o . up) / (dist - o . u)``; it stays within ``fill`` of the half field of view
    (vertical ``fov`` [deg], meshcat's default camera, and horizontal ``aspect`` times wider)
    when ``dist >= max(|o . up| / tv, |o . right| / th) + o . u``, ``tv = fill tan(fov / 2)``.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    az, el = math.radians(azimuth), math.radians(elevation)
    u = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(-u, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -u)
    o = points - centre
    tv = fill * math.tan(math.radians(0.5 * fov))
    th = tv * aspect
    need = np.maximum(np.abs(o @ up) / tv, np.abs(o @ right) / th) + o @ u
    dist = max(float(need.max()), 0.05)
    return centre + dist * u, centre
