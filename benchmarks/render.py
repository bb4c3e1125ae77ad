"""The display (:mod:`clonemotion.render`) on the software renderer CI has (Mesa llvmpipe
through EGL), 1280 x 720 — the main picture size.

Scenes: the headless cabinet (``tests/render_scenes.py``) 11.6 s into the first song's play:
the character, the avatar laid over it, four ghosts sliding in and four flashes (two just made,
two fading). The results screen 1 s in. Everything through :class:`~clonemotion.render.
renderer.Renderer` with the game's HUD over the scene (:func:`clonemotion.render.display.
overlays`: the picture the window shows), into an RGBA + depth framebuffer; the dance frame
also without the HUD (``..._scene_only``), to see the two parts' shares.

Figures (ms, the median of :data:`FRAMES` frames after a warm-up; each timed from the draw's
start to ``ctx.finish()``, so the software rasteriser's work is inside):

- ``render_frame_median_ms.1280x720_dance_4ghosts_flashes`` — goal ≤ 8 ms;
- ``render_frame_median_ms.1280x720_results``;
- ``render_frame_cpu_median_ms.<the same>``: the CPU time of the process (every thread: the
  rasteriser's too) over the same frames — the work itself, which other programs on a busy
  machine do not inflate the way they do the wall time (on an idle 2-core machine the wall time
  is below it, the rasteriser running on both cores);
- ``marker_to_frame_latency_ms.1280x720_median`` and ``..._p95``: from a
  :class:`~clonemotion.tracking.frame.MarkerFrame` handed to the machine (the play judges it,
  the avatar is reconstructed from it) to the finished frame that shows it: the machine's
  frame, the :class:`~clonemotion.render.view.FrameViewer`'s view, the draw and
  ``ctx.finish()``; the frames of the scripted dancer at 120 Hz for :data:`FRAMES` frames.
  Compare with one 60 Hz display frame, 16.7 ms (the goal: at most one).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import moderngl
import numpy as np

from benchmarks.common import Figure
from clonemotion.errors import DisplayError
from clonemotion.game.headless import DancerAtTheCabinet, load_script
from clonemotion.render.display import overlays
from clonemotion.render.gl import framebuffer, release_framebuffer, standalone_context
from clonemotion.render.renderer import Renderer
from clonemotion.render.view import FrameViewer
from tests.render_scenes import scene_machine

SIZE = (1280, 720)
FRAMES = 120
TRACKER_HZ = 120.0
DANCE_BEFORE_S = 0.4  # before the machine's stop 12 s into the play: 4 ghosts, 4 flashes


def _frame_ms(draw: Callable[[], None], ctx: moderngl.Context) -> tuple[list[float], list[float]]:
    """Each frame's wall time and the CPU time this process spent on it (all threads)."""
    for _ in range(5):
        draw()
    ctx.finish()
    times, cpu = [], []
    for _ in range(FRAMES):
        start, start_cpu = time.perf_counter(), time.process_time()
        draw()
        ctx.finish()
        times.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - start_cpu) * 1e3)
    return times, cpu


def _latency_ms(machine, now_s: float, script, renderer: Renderer, fbo,
                ctx: moderngl.Context) -> list[float]:
    """Each tracker frame from its arrival to the finished picture that shows it."""
    viewer = FrameViewer()
    dancer = DancerAtTheCabinet(script)
    times = []
    for k in range(FRAMES + 5):
        t = now_s + k / TRACKER_HZ
        machine.tick(t)
        frame = dancer.frame(machine, t)
        start = time.perf_counter()
        machine.frame(frame, t)
        renderer.draw(viewer.view(machine, t), fbo)
        ctx.finish()
        if k >= 5:
            times.append((time.perf_counter() - start) * 1e3)
    return times


def run(corpus: Path) -> list[Figure]:
    try:
        ctx = standalone_context()
    except DisplayError as error:
        print(f"render benchmarks skipped: {error}", file=sys.stderr)
        return []
    width, height = SIZE
    figures = []
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        (root / "play").mkdir()
        (root / "results").mkdir()
        machine, now = scene_machine(root / "play", "play", 12.0)
        script = load_script(root / "play" / "script.toml")
        results_machine, results_now = scene_machine(root / "results", "results", 1.0)
        dance = FrameViewer().view(machine, now - DANCE_BEFORE_S)
        results = FrameViewer().view(results_machine, results_now)
        assert len(dance.dance.ghosts) == 4 and dance.dance.flashes  # what the name says
        fbo = framebuffer(ctx, width, height)
        renderer = Renderer(ctx, width, height, overlays(ctx))
        scene_only = Renderer(ctx, width, height)
        try:
            for name, view, drawer in (("dance_4ghosts_flashes", dance, renderer),
                                       ("dance_4ghosts_flashes_scene_only", dance, scene_only),
                                       ("results", results, renderer)):
                times, cpu = _frame_ms(lambda view=view, drawer=drawer: drawer.draw(view, fbo),
                                       ctx)
                figures.append(Figure(f"render_frame_median_ms.{width}x{height}_{name}",
                                      float(np.median(times)), "ms"))
                figures.append(Figure(f"render_frame_cpu_median_ms.{width}x{height}_{name}",
                                      float(np.median(cpu)), "ms"))
            latency = _latency_ms(machine, now, script, renderer, fbo, ctx)
            figures += [
                Figure(f"marker_to_frame_latency_ms.{width}x{height}_median",
                       float(np.median(latency)), "ms"),
                Figure(f"marker_to_frame_latency_ms.{width}x{height}_p95",
                       float(np.percentile(latency, 95)), "ms"),
            ]
        finally:
            renderer.release()
            scene_only.release()
            release_framebuffer(fbo)
            ctx.release()
    return figures


if __name__ == "__main__":
    for figure in run(Path(".")):
        print(figure.line())
