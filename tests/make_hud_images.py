"""The HUD's fixed scenes, and the reference pictures made of them.

Run ``.venv/bin/python tests/make_hud_images.py`` from the repository root to draw
``tests/images/hud_play.png`` and ``tests/images/hud_results.png`` again (after a change to the
HUD that is meant to change them: look at them before committing). The tests compare the HUD
with these pictures (see ``tests/test_render_hud.py`` for the tolerance). With ``--bench`` it
times the HUD of every screen at 1280 x 720 instead (median of 300 pictures).

The views come from the headless cabinet (``tests/render_scenes.py``): the play 12 s into the
song with two of the host's status lines, and the results screen 1 s in with the advised
stretch marked (the scripted player is good enough to get no advice, and the marking is what
the picture must show). Both are drawn over the renderer's background colour with no scene.
The same module builds the other screens' views for the tests (the attract loop and the
operator's pages from a cabinet left alone).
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


# Each screen of the scripted evening and how long after it came up its picture is taken.
EVENING = {"calibration": 0.5, "select": 0.5, "play": 12.0, "results": 1.0,
           "name_entry": 0.5, "game_over": 0.5}


def evening_views(tmp: Path) -> dict[str, FrameView]:
    """The scripted evening's screens (:data:`EVENING`), from one run of the cabinet: the play
    with two status lines, the results with the stretch ``MARKED_S`` marked as advised."""
    views: dict[str, FrameView] = {}

    def grab(machine, now_s: float) -> bool:
        name = machine.state.name
        came_up = machine.transitions[-1].t_s if machine.transitions else 0.0
        if name in EVENING and name not in views and now_s - came_up >= EVENING[name]:
            views[name] = FrameViewer().view(machine, now_s, STATUS if name == "play" else ())
        return len(views) == len(EVENING)

    scene_machine(tmp, until=grab)
    results = views["results"]
    views["results"] = dataclasses.replace(results, results=dataclasses.replace(
        results.results, marked_s=MARKED_S))
    return views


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


def attract_and_operator_views(tmp: Path) -> dict[str, FrameView]:
    """The attract loop's four screens, then the operator menu opened over it: the first page,
    the tracker test fed 1.5 s of frames (the right hand seen two frames in three, the right
    foot never), the tracker source's choice, the devices' lines, the PIN page (two digits of
    four entered), a confirmation and the sync calibration."""
    from clonemotion.game.machine import Action
    from clonemotion.game.operator import Confirm, SyncCalibration
    from clonemotion.tracking.frame import MarkerFrame

    machine = attract_machine(tmp)
    viewer = FrameViewer()
    views, now = {}, 0.0
    for at, screen in ((2.0, "logo"), (12.0, "how_to_play"), (50.0, "demo"),
                       (95.0, "high_scores")):
        now = advance(machine, now, at)
        views[f"attract_{screen}"] = viewer.view(machine, now)
    machine.action(Action.SERVICE, now)
    views["operator_menu"] = viewer.view(machine, now)
    for action in (Action.RIGHT,) * 3 + (Action.SELECT, Action.RIGHT, Action.SELECT):
        machine.action(action, now)  # Tracker, then Tracker test
    rng = np.random.default_rng(1)
    for k in range(90):
        t_s = now + k / 60.0
        seen = np.array([True, True, k % 3 != 0, True, False])
        machine.frame(MarkerFrame(t_s, rng.normal(0.0, 0.5, (5, 3)), seen, sequence=k), t_s)
    now += 1.5
    views["operator_tracker_test"] = viewer.view(machine, now)
    machine.action(Action.SELECT, now)  # closes the test
    machine.action(Action.LEFT, now)  # back to the tracker source
    machine.action(Action.SELECT, now)
    views["operator_choice"] = viewer.view(machine, now)
    machine.action(Action.BACK, now)
    for action in (Action.RIGHT, Action.RIGHT, Action.SELECT):
        machine.action(action, now)  # Devices
    views["operator_lines"] = viewer.view(machine, now)
    operator = machine.state
    operator.unlocked, operator.pin, operator.pin_digits, operator.pin_digit = \
        False, "1234", [1, 2], 7
    views["operator_pin"] = viewer.view(machine, now)
    operator.unlocked = True
    operator.pages.append(Confirm("Clear the bookkeeping (coins, plays)? Credits held and "
                                  "high scores stay.", lambda: None))
    views["operator_confirm"] = viewer.view(machine, now)
    operator.pages[-1] = SyncCalibration(now)
    views["operator_sync"] = viewer.view(machine, now + 3.1)
    return views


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


def bench(width: int = 1280, height: int = 720,
          frames: int = 300) -> dict[str, tuple[float, float]]:
    """Per screen, the median milliseconds of one HUD picture drawn and finished, of the wall
    clock and of this process's CPU time (on llvmpipe the GPU's work is this process's threads:
    the CPU time is what a busy machine does not inflate), over ``frames`` pictures after a few
    to fill the text cache."""
    import tempfile
    import time

    from clonemotion.render.gl import framebuffer, standalone_context
    from clonemotion.render.screens import Hud

    with tempfile.TemporaryDirectory() as folder:
        views = evening_views(Path(folder) / "evening")
        views.update(attract_and_operator_views(Path(folder) / "attract"))
    ctx = standalone_context()
    fbo = framebuffer(ctx, width, height)
    fbo.use()
    hud = Hud(ctx)
    medians = {}
    for name, view in views.items():
        for _ in range(5):
            hud.draw(view, width, height)
        times = []
        for _ in range(frames):
            fbo.clear(*BACKGROUND, 1.0)
            ctx.finish()
            start, cpu = time.perf_counter(), time.process_time()
            hud.draw(view, width, height)
            ctx.finish()
            times.append((time.perf_counter() - start, time.process_time() - cpu))
        wall, cpu = np.median(times, axis=0) * 1000.0
        medians[name] = (float(wall), float(cpu))
    hud.release()
    ctx.release()
    return medians


def main() -> None:
    import argparse
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bench", action="store_true",
                        help="time the HUD of every screen at 1280 x 720 instead")
    if parser.parse_args().bench:
        print(f"{'screen':24s} {'wall':>9s} {'cpu':>9s}")
        for name, (wall, cpu) in bench().items():
            print(f"{name:24s} {wall:6.2f} ms {cpu:6.2f} ms")
        return
    IMAGES.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        views = evening_views(Path(folder))
        for name in ("play", "results"):
            path = IMAGES / f"hud_{name}.png"
            save_png(render(views[name], *REFERENCE_SIZE), path)
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
