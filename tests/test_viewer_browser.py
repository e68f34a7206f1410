"""The saved viewer page rendered by headless Chromium (WebGL on SwiftShader): pixels, not mocks.

Screenshots are kept under ``tests/artifacts/`` (gitignored) for a look after a failure.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.colors
import matplotlib.image
import numpy as np
import pytest

from pcc_pin import load_arm
from pcc_pin.viewer import ArmViewer
from pcc_pin.viewer.example import EXAMPLE_Q, write_example
from pcc_pin.viewer.scene import PALETTE
from pcc_pin.viewer.screenshot import find_chromium, screenshot

ARTIFACTS = Path(__file__).parent / "artifacts"
ARTIFACTS.mkdir(exist_ok=True)  # gitignored: a fresh clone has none
CHROMIUM = find_chromium()

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="needs headless Chromium (/usr/bin/chromium: apt-get install chromium)",
    ),
]

GUI_BAR_ROWS = 25  # meshcat's black "Open Controls" bar at the top right
Q_A = np.array([0.3, 1.2, 2.4, -1.0, -1.0, 1.4])
Q_B = np.array([2.0, 0.6, -0.5, 1.5, 1.0, -1.2])


def read_rgb(png: Path) -> np.ndarray:
    """(H, W, 3) floats in [0, 1]."""
    return np.asarray(matplotlib.image.imread(png))[..., :3].astype(float)


def colour_pixels(
    img: np.ndarray, rgb: tuple[float, float, float], min_saturation: float
) -> np.ndarray:
    """Mask of pixels with ``rgb``'s hue (within 15 deg), saturated and not dark: robust to the
    viewer's lighting (which scales brightness and, with translucency, saturation)."""
    hsv = matplotlib.colors.rgb_to_hsv(img)
    h0 = matplotlib.colors.rgb_to_hsv(np.array(rgb))[0]
    dh = np.abs(hsv[..., 0] - h0)
    dh = np.minimum(dh, 1.0 - dh)
    return (dh < 15 / 360) & (hsv[..., 1] > min_saturation) & (hsv[..., 2] > 0.2)


def render(arm, q, name: str, **options) -> np.ndarray:
    viewer = ArmViewer(arm, show_frames=False, **options)
    try:
        viewer.display(q)
        viewer.frame_camera()
        page = viewer.save_html(ARTIFACTS / f"{name}.html")
    finally:
        viewer.close()
    return read_rgb(screenshot(page, ARTIFACTS / f"{name}.png", size=(800, 600)))


def assert_not_blank(img: np.ndarray) -> None:
    assert img.shape == (600, 800, 3)
    black = (img.max(axis=2) < 0.05).mean()
    assert black < 0.5, f"{black:.0%} of the canvas is black: WebGL did not render"
    assert img.std() > 0.02, "the canvas is uniform"


def test_every_segment_is_visible_and_configurations_differ():
    arm = load_arm("katzschmann2019")
    a = render(arm, Q_A, "viewer_a")
    b = render(arm, Q_B, "viewer_b")
    for img, name in ((a, "a"), (b, "b")):
        assert_not_blank(img)
        for i, rgb in enumerate(PALETTE[:3]):
            count = int(colour_pixels(img, rgb, 0.5).sum())
            assert count >= 100, f"segment {i + 1} colour {rgb} covers {count} pixels in {name}"
    changed = (np.abs(a - b).max(axis=2) > 0.1).mean()
    assert changed > 0.01, f"only {changed:.2%} of the pixels changed between two configurations"
    # each segment's pixels moved too, not just some other part of the picture
    for rgb in PALETTE[:3]:
        ya, xa = np.nonzero(colour_pixels(a, rgb, 0.5))
        yb, xb = np.nonzero(colour_pixels(b, rgb, 0.5))
        assert np.hypot(xa.mean() - xb.mean(), ya.mean() - yb.mean()) > 3, rgb


def test_example_page_shows_the_augmented_robot():
    """The README picture's scene: translucent tubes, the rigid chain dark inside them."""
    page = write_example(load_arm("katzschmann2019"), ARTIFACTS / "viewer_docs.html")
    img = read_rgb(screenshot(page, ARTIFACTS / "viewer_docs.png", size=(800, 600)))
    assert_not_blank(img)
    for i, rgb in enumerate(PALETTE[:3]):
        count = int(colour_pixels(img, rgb, 0.15).sum())
        assert count >= 100, f"segment {i + 1} colour {rgb} covers {count} pixels"
    # joints, links, point masses; below the (black) "Open Controls" bar of the page
    dark = int((img[GUI_BAR_ROWS:].max(axis=2) < 0.35).sum())
    assert dark >= 300, f"only {dark} dark pixels: the augmented robot is not visible"
    plain = render(load_arm("katzschmann2019"), EXAMPLE_Q, "viewer_plain")
    assert int((plain[GUI_BAR_ROWS:].max(axis=2) < 0.35).sum()) < 100  # without it: none
