"""Screenshots of saved viewer pages with headless Chromium (for docs and browser tests).

WebGL in headless Chromium: with ``--disable-gpu`` Chromium renders WebGL on SwiftShader
(a CPU implementation) through ANGLE; ``--use-angle=swiftshader --enable-unsafe-swiftshader``
asks for exactly that and keeps it working on versions where the silent fallback is gone.
``--use-gl=swiftshader`` (the old spelling) gives a black canvas on current Chromium.
``--virtual-time-budget`` lets the page's asynchronous scene loading finish before the shot.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from ..errors import InputError

CHROMIUM_CANDIDATES: tuple[str, ...] = (
    "/usr/bin/chromium",
    "chromium",
    "chromium-browser",
    "google-chrome",
)

#: Flags for a sandbox-free, network-free, GPU-free headless run (CI containers).
HEADLESS_FLAGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable, or None."""
    for c in CHROMIUM_CANDIDATES:
        found = shutil.which(c)
        if found:
            return found
    return None


def screenshot(
    html_path: str | Path,
    png_path: str | Path,
    *,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 5000,
    chromium: str | None = None,
    extra_flags: Sequence[str] = (),
    timeout_s: float = 60.0,
) -> Path:
    """Open the page ``html_path`` in headless Chromium and write a PNG of ``size`` pixels.

    Raises:
        InputError: no Chromium found, the page does not exist, or no PNG was produced.
    """
    html = Path(html_path).resolve()
    if not html.is_file():
        raise InputError(f"html_path {str(html)!r} does not exist")
    exe = chromium or find_chromium()
    if exe is None:
        raise InputError("no Chromium found (apt-get install chromium)")
    png = Path(png_path).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="pcc-pin-chromium-") as profile:
        cmd = [
            exe,
            *HEADLESS_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={int(budget_ms)}",
            *extra_flags,
            f"--screenshot={png}",
            html.as_uri(),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
    if not png.is_file():
        raise InputError(
            f"chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr[-500:]}"
        )
    return png
