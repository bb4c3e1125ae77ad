"""Soak: hours of the headless cabinet on the simulated clock, with offscreen rendering.

The cabinet is the one ``clonemotion play --headless`` runs (:func:`clonemotion.game.host.
open_cabinet` over a copy of the bundled songs, pay mode, every play recorded, the store on
disk) driven by :func:`clonemotion.game.headless.run_headless`: attract loops with their demo
plays, and every ``--game-every-min`` simulated minutes a coin-up (two coins, start) and a game
of synthetic dancers (calibration, songs chosen on the wheel or by its timeout, results, name
entry, practice offers, game over — each screen's own timers do the rest). Every
``--render-every`` ticks the frame is drawn offscreen (:func:`clonemotion.render.display.
offscreen`, ``--size`` 320x180).

Measured, after a warm-up (the first game and attract loop: every song prepared, every screen
drawn once): resident memory growth (``/proc/self/status`` VmRSS, each simulated minute after a
garbage collection and glibc's ``malloc_trim``, so that it is memory in use and not the heap's
high-water mark; what the cabinet holds comes and goes with the songs prepared for the body
playing, so the growth is the highest sample of the first quarter after the warm-up against
the highest of the last quarter), open file descriptors
(``/proc/self/fd``) and the GL objects alive in the offscreen context (buffers, textures,
vertex arrays, programs, framebuffers, renderbuffers, samplers: the names the driver answers
``glIs*`` for, so an object dropped without ``release`` counts too). Limits: RSS growth
< 5 MB, no more fds or GL objects at the end than after the warm-up.

    .venv/bin/python scripts/soak.py --hours 24

prints ``name: value unit`` lines and exits 1 when a limit is broken.
``tests/test_reliability_soak.py`` runs 10 simulated minutes.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import random
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from clonemotion.config import load_config  # noqa: E402
from clonemotion.game.headless import TICK_HZ, Dancer, Press, Script, run_headless  # noqa: E402
from clonemotion.game.host import open_cabinet  # noqa: E402
from clonemotion.game.machine import Action, Machine  # noqa: E402
from clonemotion.songs import SongList  # noqa: E402

EPOCH = datetime(2026, 12, 22, 10, 0, tzinfo=UTC)
RSS_LIMIT_MB = 5.0
GL_KINDS = ("Buffer", "Texture", "VertexArray", "Program", "Framebuffer", "Renderbuffer",
            "Sampler", "Shader", "Query")
PLAYERS = (Dancer(1.62, 0.08, 0.004), Dancer(1.81, 0.15, 0.006, {"right_hand": 0.7}),
           Dancer(1.70, 0.05, 0.003), Dancer(1.55, 0.2, 0.005, {"left_foot": 1.2}))


def rss_mb() -> float:
    """Resident memory of this process (MB), once the C heap has handed back what it holds
    free (glibc's ``malloc_trim``): what is in use, not the high-water mark of a moment."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the resident size as it is
        pass
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


class GLNames:
    """Counts the GL objects alive in the current context by asking the driver about every
    name up to ``highest`` (GL hands out small integers, reusing freed ones)."""

    def __init__(self, highest: int = 4096) -> None:
        egl = ctypes.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        kind = ctypes.CFUNCTYPE(ctypes.c_ubyte, ctypes.c_uint)
        self.highest = highest
        self.tests = {}
        for name in GL_KINDS:
            address = egl.eglGetProcAddress(f"glIs{name}".encode())
            if address:
                self.tests[name] = kind(address)

    def count(self) -> dict[str, int]:
        return {name: sum(test(number) for number in range(1, self.highest + 1))
                for name, test in self.tests.items()}


@dataclass
class Driver:
    """The venue's players: a coin-up every ``game_every_s`` while the attract loop shows,
    then a few presses on the wheel; every ``render_every`` ticks a picture; a sample of the
    figures each simulated minute."""

    offscreen: object
    viewer: object
    render_every: int
    game_every_s: float
    warmup_s: float
    seed: int
    tick: int = 0
    next_game_s: float = 105.0  # after one whole attract loop, its demo play included
    pending: list = field(default_factory=list)
    samples: list = field(default_factory=list)  # (t_s, rss MB, fds, GL objects)
    warm: tuple | None = None
    pictures: int = 0
    games: int = 0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)
        self.gl = GLNames()

    def __call__(self, machine: Machine, now_s: float) -> None:
        state = machine.state.name
        if state == "attract" and now_s >= self.next_game_s and not self.pending:
            self.pending = [(now_s + 0.3, Action.COIN), (now_s + 0.8, Action.COIN),
                            (now_s + 1.5, Action.START)]
            self.next_game_s = now_s + self.game_every_s
            self.games += 1
        if state == "select" and not self.pending and self.rng.random() < 0.01:
            self.pending = [(now_s + 0.2 * k, self.rng.choice((Action.LEFT, Action.RIGHT)))
                            for k in range(1, self.rng.randint(1, 4))]
            self.pending.append((now_s + 1.0, Action.SELECT))
        while self.pending and self.pending[0][0] <= now_s:
            machine.action(self.pending.pop(0)[1], now_s)
        if self.tick % self.render_every == 0:
            self.offscreen.render(self.viewer.view(machine, now_s))
            self.pictures += 1
        if self.tick % int(60 * TICK_HZ) == 0:
            self.sample(now_s)
        self.tick += 1

    def sample(self, now_s: float) -> None:
        gc.collect()
        with self.offscreen.ctx:
            objects = sum(self.gl.count().values())
        sample = (now_s, rss_mb(), open_fds(), objects)
        self.samples.append(sample)
        if self.warm is None and now_s >= self.warmup_s:
            self.warm = sample


def make_venue(folder: Path, songs_per_credit: int = 3, offered: tuple[str, ...] | None = None
               ) -> Path:
    """A copy of the bundled songs (only ``offered`` on the wheel, when given), pay mode (two
    coins a credit), plays recorded."""
    shutil.copytree(ROOT / "songs", folder / "songs", ignore=shutil.ignore_patterns(".cache"))
    if offered is not None:
        listing = SongList.load(folder / "songs")
        for song_id in listing.ids():
            listing.set_enabled(song_id, song_id in offered)
        listing.save()
    settings = folder / "config.toml"
    settings.write_text('[songs]\nfolder = "songs"\n[plays]\nfolder = "plays"\n'
                        '[cabinet]\ncoin_mode = "pay"\ncoins_per_credit = 2\n'
                        f'songs_per_credit = {songs_per_credit}\n')
    return settings


def soak(hours: float, *, render_every: int = 30, size: tuple[int, int] = (320, 180),
         game_every_min: float = 12.0, warmup_min: float | None = None, seed: int = 1,
         songs_per_credit: int = 3, offered: tuple[str, ...] | None = None,
         folder: Path | None = None) -> dict:
    """Run the cabinet for ``hours`` simulated hours; the figures."""
    from clonemotion.render.display import offscreen
    from clonemotion.render.view import FrameViewer

    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as temporary:
        venue = Path(folder or temporary)
        config = load_config(make_venue(venue, songs_per_credit, offered))
        end_s = hours * 3600.0
        # by default the first game and the attract loop after it (every screen drawn)
        warmup_s = warmup_min * 60.0 if warmup_min is not None else min(
            end_s / 4, 105.0 + game_every_min * 60.0 + 105.0)
        machine = open_cabinet(config, EPOCH, seed=seed)
        never = Press(Action.COIN, t_s=end_s + 1.0)  # keeps the host going to end_s
        script = Script((never,), PLAYERS, seed=seed, end_s=end_s)
        screen = offscreen(*size)
        fds_before = open_fds()
        try:
            driver = Driver(screen, FrameViewer(), render_every, game_every_min * 60.0,
                            warmup_s, seed)
            lines: list[str] = []
            run_headless(machine, script, report=lines.append, on_tick=driver)
            driver.sample(end_s)
        finally:
            screen.close()
            machine.cabinet.credits.credits.close()
        samples = driver
        samples.offscreen = samples.viewer = None  # the figures stay, the pictures go
        del screen, driver, machine
        gc.collect()
        fds_after_close = open_fds()
        plays = len(list((venue / "plays").iterdir())) if (venue / "plays").is_dir() else 0
    warm = samples.warm or samples.samples[0]
    last = samples.samples[-1]
    # What the cabinet holds depends on the moment (the songs prepared for the body playing,
    # 1 to 3 of them, ~10 MB each; a session): the growth is the first quarter after the
    # warm-up against the last, highest sample against highest (when the most is held); the
    # lowest against lowest is kept as a figure, but which songs are held then varies.
    after = [sample[1] for sample in samples.samples if sample[0] >= warm[0]]
    quarter = max(1, len(after) // 4)
    first, final = after[:quarter], after[-quarter:]
    return {"simulated_hours": hours, "wall_s": time.perf_counter() - started,
            "rss_warm_mb": warm[1], "rss_end_mb": last[1],
            "rss_quiet_growth_mb": min(final) - min(first),
            "rss_peak_growth_mb": max(final) - max(first),
            "rss_end_minus_warm_mb": last[1] - warm[1], "fds_warm": warm[2], "fds_end": last[2],
            "fds_before": fds_before, "fds_after_close": fds_after_close,
            "gl_objects_warm": warm[3], "gl_objects_end": last[3],
            "pictures": samples.pictures, "games": samples.games, "plays": plays,
            "results": sum("--finished--> results" in line for line in lines),
            "samples": samples.samples}


def problems(figures: dict) -> list[str]:
    found = []
    if figures["rss_peak_growth_mb"] >= RSS_LIMIT_MB:
        found.append(f"resident memory grew {figures['rss_peak_growth_mb']:.1f} MB after the "
                     f"warm-up (limit {RSS_LIMIT_MB:g} MB)")
    if figures["fds_end"] > figures["fds_warm"]:
        found.append(f"file descriptors: {figures['fds_warm']} after the warm-up, "
                     f"{figures['fds_end']} at the end")
    if figures["fds_after_close"] > figures["fds_before"]:
        found.append(f"file descriptors: {figures['fds_before']} before the cabinet, "
                     f"{figures['fds_after_close']} after it closed")
    if figures["gl_objects_end"] > figures["gl_objects_warm"]:
        found.append(f"GL objects: {figures['gl_objects_warm']} after the warm-up, "
                     f"{figures['gl_objects_end']} at the end")
    return found


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--render-every", type=int, default=30, help="ticks (60 a second)")
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--game-every-min", type=float, default=12.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.lower().split("x"))
    figures = soak(args.hours, render_every=args.render_every, size=(width, height),
                   game_every_min=args.game_every_min, seed=args.seed)
    print(f"soak_simulated_time: {3600 * figures['simulated_hours']:g} s")
    print(f"soak_wall_time: {figures['wall_s']:.0f} s")
    print(f"soak_games: {figures['games']} x")
    print(f"soak_results: {figures['results']} x")
    print(f"soak_pictures: {figures['pictures']} x")
    print(f"soak_rss_after_warmup: {figures['rss_warm_mb']:.1f} MB")
    print(f"soak_rss_growth: {figures['rss_peak_growth_mb']:.2f} MB")
    print(f"soak_rss_quiet_growth: {figures['rss_quiet_growth_mb']:.2f} MB")
    print(f"soak_rss_end_minus_warmup: {figures['rss_end_minus_warm_mb']:.2f} MB")
    print(f"soak_fds_after_warmup: {figures['fds_warm']} x")
    print(f"soak_fds_end: {figures['fds_end']} x")
    print(f"soak_fds_leaked_after_close: {figures['fds_after_close'] - figures['fds_before']} x")
    print(f"soak_gl_objects_after_warmup: {figures['gl_objects_warm']} x")
    print(f"soak_gl_objects_end: {figures['gl_objects_end']} x")
    found = problems(figures)
    for problem in found:
        print(f"  {problem}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
