"""Render the viewer's example scene: an offline page and (with Chromium) the README picture.

.venv/bin/python scripts/view_example.py         # docs/viewer.png (+ out/viewer_example.html)
.venv/bin/python scripts/view_example.py --live  # serve it; Ctrl-C to stop
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pcc_pin import load_arm
from pcc_pin.viewer.example import example_viewer, write_example
from pcc_pin.viewer.screenshot import screenshot


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--html", type=Path, default=Path("out/viewer_example.html"))
    parser.add_argument("--png", type=Path, default=Path("docs/viewer.png"))
    parser.add_argument("--size", default="800x600", help="screenshot WIDTHxHEIGHT in pixels")
    parser.add_argument(
        "--live", action="store_true", help="serve the scene instead of writing files"
    )
    args = parser.parse_args(argv)
    arm = load_arm("katzschmann2019")
    if args.live:
        viewer = example_viewer(arm)
        print(f"viewer at {viewer.url}; press Ctrl-C to stop", flush=True)
        try:
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            viewer.close()
        return 0
    page = write_example(arm, args.html)
    print(f"wrote {page}")
    width, height = (int(v) for v in args.size.lower().split("x"))
    png = screenshot(page, args.png, size=(width, height))
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
