"""The play itself (:class:`clonemotion.game.Session`): a whole song replayed headless, and the
work of one live frame.

Data: a bundled song's dance over and over, cut to 180 s (:func:`benchmarks.retarget.
three_minutes`), its chart (:func:`clonemotion.evaluate.build_chart`), and a take of the synthetic
dancer at 120 Hz following 100 ms late with 5 mm of tracker noise and 5 % of the marker samples
lost (:func:`clonemotion.tracking.synthetic.perform`).

Figures:

- ``replay_3min_120hz.<song>`` (s): the whole replay as ``clonemotion replay`` runs it once the
  recording is read: a :class:`~clonemotion.tracking.frame.MarkerFrame` made from each sample,
  every one fed through a new Session, and ``finish()`` (the final evaluation); the best of
  two runs after a warm-up. ``replay_speed_vs_real_time.<song>`` (x): 180 s over that time —
  the goal is ≥ 100 x. For First Steps (two judged limbs) and Thunder Stomp (four).
- ``live_tick_median`` and ``live_tick_p99`` (µs): the work of one live frame, for 5000
  consecutive frames of First Steps from the start of the song: labeling the frame's point
  cloud (the five markers shuffled with two ghost points, :func:`~clonemotion.tracking.
  synthetic.scramble`, by :meth:`~clonemotion.tracking.labeling.Labeler.label`), the pose
  (:meth:`~clonemotion.body.reconstruct.Reconstructor.update`) and the judging
  (:meth:`~clonemotion.game.Session.feed`), each frame timed with ``time.perf_counter_ns`` —
  the goals are ≤ 250 µs median and ≤ 1000 µs p99; ``live_tick_labeling_median``,
  ``live_tick_reconstruction_median`` and ``live_tick_session_median`` (µs): the three parts.
- ``prepare_play.<song>`` (ms): what entering the play screen costs
  (:func:`~clonemotion.game.session.prepare_play`: the dance retargeted onto a 1.60 m player
  and its chart), with the song's cache holding its mapped dance and contacts, as on a cabinet
  after the song's first play; ``prepare_play_cache_cold.<song>`` (ms): the same with the cache
  emptied first (the BVH parsed and mapped again, the entries written). Best of three, on a
  copy of the bundled song.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import SONGS_FOLDER, Figure, best_time_s
from benchmarks.retarget import three_minutes
from clonemotion.body import calibration_of_body
from clonemotion.body.reconstruct import Reconstructor
from clonemotion.evaluate import build_chart
from clonemotion.game import Session, prepare_play
from clonemotion.kinematics import Body
from clonemotion.songs import load_song
from clonemotion.songs.cache import CACHE_FOLDER
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.labeling import Labeler
from clonemotion.tracking.synthetic import perform, scramble

SONGS = ("first-steps", "thunder-stomp")
TRACKER_HZ = 120.0
DELAY_S = 0.1
LIVE_FRAMES = 5000
GHOSTS_PER_FRAME = 2
STATURE_M = 1.72  # the bundled songs' dancer


def _replay(chart, t_s: np.ndarray, positions_m: np.ndarray, visible: np.ndarray) -> Session:
    session = Session(chart)
    for t, p, v in zip(t_s.tolist(), positions_m, visible):
        session.feed(MarkerFrame(t, p, v))
    session.finish()
    return session


def replay_figures(song: str) -> list[Figure]:
    motion = three_minutes(song)
    chart = build_chart(motion)
    t_s = np.arange(0.0, motion.duration_s, 1.0 / TRACKER_HZ)
    positions, visible = perform(motion, t_s, delay_s=DELAY_S, noise_m=0.005, dropout=0.05)
    replay_s = best_time_s(lambda: _replay(chart, t_s, positions, visible), repeats=2)
    name = song.replace("-", "_")
    return [Figure(f"replay_3min_120hz.{name}", replay_s, "s"),
            Figure(f"replay_speed_vs_real_time.{name}", 180.0 / replay_s, "x")]


def live_ticks(song: str = "first-steps", frames: int = LIVE_FRAMES) -> np.ndarray:
    """Nanoseconds of labeling, reconstruction and judging for each of ``frames`` consecutive
    live frames from the start of the song, ``(frames, 3)``."""
    motion = three_minutes(song)
    chart = build_chart(motion)
    t_s = np.arange(frames) / TRACKER_HZ
    positions, visible = perform(motion, t_s, delay_s=DELAY_S, noise_m=0.005, dropout=0.05)
    clouds = scramble(t_s, positions, visible, ghosts_per_frame=GHOSTS_PER_FRAME,
                      seed=1).clouds
    seed_pose = perform(motion, t_s[:1], delay_s=DELAY_S)[0][0]  # the calibration pose
    calibration = calibration_of_body(Body.from_stature(STATURE_M))

    def pipeline():
        return Labeler(TRACKER_HZ, seed=seed_pose), Reconstructor(calibration), Session(chart)

    labeler, reconstructor, session = pipeline()
    for cloud in clouds[:300]:  # warm-up on a pipeline of its own
        frame = labeler.label(cloud)
        reconstructor.update(frame)
        session.feed(frame)
    labeler, reconstructor, session = pipeline()
    ticks = np.empty((frames, 3), dtype=np.int64)
    clock = time.perf_counter_ns
    for k, cloud in enumerate(clouds):
        start = clock()
        frame = labeler.label(cloud)
        labeled = clock()
        reconstructor.update(frame)
        posed = clock()
        session.feed(frame)
        ticks[k] = labeled - start, posed - labeled, clock() - posed
    return ticks


def prepare_figures(song: str) -> list[Figure]:
    calibration = calibration_of_body(Body.from_stature(1.60))
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / song
        shutil.copytree(SONGS_FOLDER / song, copy, ignore=shutil.ignore_patterns(CACHE_FOLDER))
        package = load_song(copy)

        def cold() -> None:
            shutil.rmtree(copy / CACHE_FOLDER, ignore_errors=True)
            prepare_play(package, calibration)

        cold_s = best_time_s(cold, repeats=3)
        warm_s = best_time_s(lambda: prepare_play(package, calibration), repeats=3)
    name = song.replace("-", "_")
    return [Figure(f"prepare_play.{name}", warm_s * 1000.0, "ms"),
            Figure(f"prepare_play_cache_cold.{name}", cold_s * 1000.0, "ms")]


def run(corpus: Path) -> list[Figure]:
    figures = [figure for song in SONGS for figure in replay_figures(song)]
    figures += [figure for song in SONGS for figure in prepare_figures(song)]
    ticks_us = live_ticks() / 1000.0
    total = ticks_us.sum(axis=1)
    medians = np.median(ticks_us, axis=0)
    return figures + [
        Figure("live_tick_median", float(np.median(total)), "us"),
        Figure("live_tick_p99", float(np.percentile(total, 99)), "us"),
        Figure("live_tick_labeling_median", float(medians[0]), "us"),
        Figure("live_tick_reconstruction_median", float(medians[1]), "us"),
        Figure("live_tick_session_median", float(medians[2]), "us"),
    ]
