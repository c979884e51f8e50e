"""Fixtures for the viewer tests: a headless Chromium (Debian's, driven by Playwright) and pixel helpers."""

from __future__ import annotations

import io
import os
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from skyemu.viewer.server import CHROMIUM
from skyemu.viewer.server import HEADLESS_CHROMIUM_ARGS as CHROMIUM_ARGS

VIEWPORT = {"width": 1280, "height": 800}
SCENE_CLIP = {"x": 0, "y": 160, "width": 860, "height": 640}  # the 3-D canvas left of the panel


def _why_no_browser() -> str | None:
    if not os.path.exists(CHROMIUM):
        return f"{CHROMIUM} is missing (apt-get install chromium; `make test` installs it)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright; `make install` installs it)"
    try:
        import viser  # noqa: F401
    except ImportError:
        return "viser is not installed (pip install 'skyemu[viewer]')"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    reason = _why_no_browser()
    if reason:
        pytest.skip(reason)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


def pixels(png: bytes) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PNG screenshot."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def not_blank(img: np.ndarray) -> bool:
    """More than a flat colour: many distinct colours and real contrast."""
    flat = img.reshape(-1, 3)
    colours = np.unique(flat[:: max(1, len(flat) // 20000)], axis=0)
    return len(colours) > 50 and float(flat.std()) > 10.0


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels whose colour differs by more than 12 levels."""
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 12).mean())


class Stepper:
    """Steps a simulation in a background thread (paced by its own pacer) until stopped."""

    def __init__(self, sim, until: float) -> None:
        self.sim = sim
        self.until = until
        self.stop = False
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            while not self.stop and self.sim.t < self.until:
                self.sim.step(25)
        except BaseException as e:  # surfaced by the test
            self.error = e

    def __enter__(self) -> Stepper:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop = True
        self.thread.join(timeout=30)
        self.sim.close()


@pytest.fixture
def shots_dir(tmp_path: Path) -> Path:
    return Path(os.environ.get("SKYEMU_SHOTS", tmp_path))
