"""The HUD's fixed scenes, and the reference pictures made of them.

Run ``.venv/bin/python tests/make_hud_images.py`` from the repository root to draw
``tests/images/hud_play.png`` and ``tests/images/hud_results.png`` again (after a change to the
HUD that is meant to change them: look at them before committing). The tests compare the HUD
with these pictures (see ``tests/test_render_hud.py`` for the tolerance).

The views come from the headless cabinet (``tests/render_scenes.py``): the play 12 s into the
song with two of the host's status lines, and the results screen 1 s in with the advised
stretch marked (the scripted player is good enough to get no advice, and the marking is what
the picture must show). Both are drawn over the renderer's background colour with no scene.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from the checkout
    sys.path.insert(0, str(ROOT))

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

from clonemotion.config import load_config  # noqa: E402
from clonemotion.game.host import open_cabinet  # noqa: E402
from clonemotion.render.view import FrameView, FrameViewer  # noqa: E402
from tests.render_scenes import EPOCH, scene_machine, venue  # noqa: E402

IMAGES = ROOT / "tests" / "images"
REFERENCE_SIZE = (640, 360)
BACKGROUND = (0.055, 0.06, 0.11)  # the renderer's clear colour
STATUS = ("tracker not answering", "no sound: running on the system clock")
MARKED_S = (20.0, 26.0)


def play_view(tmp: Path) -> FrameView:
    """The play, 12 s into the first song, with two status lines."""
    machine, now = scene_machine(tmp, "play", 12.0)
    return FrameViewer().view(machine, now, STATUS)


def results_view(tmp: Path) -> FrameView:
    """The results screen 1 s in, the stretch ``MARKED_S`` marked as advised."""
    machine, now = scene_machine(tmp, "results", 1.0)
    view = FrameViewer().view(machine, now)
    return dataclasses.replace(view, results=dataclasses.replace(view.results,
                                                                 marked_s=MARKED_S))


def attract_machine(tmp: Path):
    """A cabinet left alone in its attract loop (started at 0 s)."""
    machine = open_cabinet(load_config(venue(tmp)), EPOCH, seed=3)
    machine.begin(0.0)
    return machine


def advance(machine, start_s: float, end_s: float, step_s: float = 0.25) -> float:
    """Tick the machine from ``start_s`` to ``end_s``; the time it stopped at."""
    now = start_s
    for now in np.arange(start_s, end_s + 1e-9, step_s):
        machine.tick(float(now))
    return float(now)


def render(view: FrameView, width: int, height: int, hud=None, ctx=None) -> np.ndarray:
    """The HUD of ``view`` over the background: ``(height, width, 4)`` uint8, top row first."""
    from clonemotion.render.gl import framebuffer, release_framebuffer, standalone_context
    from clonemotion.render.screens import Hud

    own_ctx = ctx is None
    ctx = ctx if ctx is not None else standalone_context()
    own_hud = hud is None
    hud = hud if hud is not None else Hud(ctx)
    fbo = framebuffer(ctx, width, height)
    try:
        fbo.use()
        fbo.clear(*BACKGROUND, 1.0)
        hud.draw(view, width, height)
        pixels = np.frombuffer(fbo.read(components=4), np.uint8).reshape(height, width, 4)
        return pixels[::-1].copy()
    finally:
        release_framebuffer(fbo)
        if own_hud:
            hud.release()
        if own_ctx:
            ctx.release()


def save_png(pixels: np.ndarray, path: Path) -> None:
    import pygame

    height, width = pixels.shape[:2]
    surface = pygame.image.frombuffer(np.ascontiguousarray(pixels).tobytes(), (width, height),
                                      "RGBA")
    pygame.image.save(surface, str(path))


def load_png(path: Path) -> np.ndarray:
    import pygame

    surface = pygame.image.load(str(path))
    width, height = surface.get_size()
    return np.frombuffer(pygame.image.tobytes(surface, "RGBA"), np.uint8).reshape(
        height, width, 4).copy()


def main() -> None:
    import tempfile

    IMAGES.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        for name, make in (("play", play_view), ("results", results_view)):
            tmp = Path(folder) / name
            tmp.mkdir()
            pixels = render(make(tmp), *REFERENCE_SIZE)
            save_png(pixels, IMAGES / f"hud_{name}.png")
            print(f"wrote {IMAGES / f'hud_{name}.png'}")


if __name__ == "__main__":
    main()
