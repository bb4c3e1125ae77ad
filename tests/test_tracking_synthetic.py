"""The synthetic dancer (clonemotion.tracking.synthetic): delay, amplitude, noise, dropouts and
ghosts do what they say, and the source delivers them on an injected clock."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clonemotion.kinematics.markers import MARKERS, markers_from_positions
from clonemotion.tracking import MarkerFrame
from clonemotion.tracking.source import MarkerSource, PointCloud
from clonemotion.tracking.synthetic import SyntheticSource, perform, sample_markers, scramble

SONG = Path(__file__).resolve().parents[1] / "songs" / "first-steps" / "choreo.toml"


@pytest.fixture(scope="module")
def motion():
    from clonemotion.songs.choreo import load_choreography

    return load_choreography(SONG)


def test_without_options_the_markers_are_the_motions_joints(motion):
    t_s = motion.times_s
    positions, visible = perform(motion, t_s)
    truth = markers_from_positions(motion.skeleton, motion.positions_m)
    np.testing.assert_allclose(positions, truth, atol=1e-12)
    assert visible.all()


def test_between_frames_the_markers_are_interpolated_and_clamped_at_the_ends(motion):
    truth = markers_from_positions(motion.skeleton, motion.positions_m)
    half = (np.arange(3) + 0.5) / motion.fps
    np.testing.assert_allclose(sample_markers(motion, half), (truth[:3] + truth[1:4]) / 2,
                               atol=1e-12)
    outside = sample_markers(motion, np.array([-1.0, motion.duration_s + 5.0]))
    np.testing.assert_allclose(outside, truth[[0, -1]], atol=1e-12)


def test_a_delay_shows_the_motion_late(motion):
    t_s = np.arange(100, 200) / motion.fps
    late, _ = perform(motion, t_s, delay_s=10 / motion.fps)
    on_time, _ = perform(motion, t_s - 10 / motion.fps)
    np.testing.assert_allclose(late, on_time, atol=1e-12)
    varying, _ = perform(motion, t_s, delay_s=lambda t: np.where(t < t_s[50], 0.0, 0.1))
    np.testing.assert_allclose(varying[:50], perform(motion, t_s[:50])[0], atol=1e-12)
    np.testing.assert_allclose(varying[50:], perform(motion, t_s[50:] - 0.1)[0], atol=1e-12)


def test_amplitude_scales_a_limbs_excursion_about_its_mean_only(motion):
    t_s = motion.times_s
    plain, _ = perform(motion, t_s)
    small, _ = perform(motion, t_s, amplitude={"right_hand": 0.5})
    right = MARKERS.index("right_hand")
    others = [i for i in range(len(MARKERS)) if i != right]
    np.testing.assert_allclose(small[:, others], plain[:, others], atol=1e-12)
    floor_point = motion.positions_m[:, 0].copy()
    floor_point[:, 1] = 0
    offset_plain = plain[:, right] - floor_point
    offset_small = small[:, right] - floor_point
    np.testing.assert_allclose(offset_small.mean(axis=0), offset_plain.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(offset_small - offset_small.mean(axis=0),
                               0.5 * (offset_plain - offset_plain.mean(axis=0)), atol=1e-12)
    with pytest.raises(ValueError, match="right_hand"):
        perform(motion, t_s, amplitude={"right_fist": 0.5})


def test_noise_has_the_asked_spread_and_the_seed_repeats_it(motion):
    t_s = motion.times_s
    plain, _ = perform(motion, t_s)
    noisy, _ = perform(motion, t_s, noise_m=0.003, seed=4)
    assert np.std(noisy - plain) == pytest.approx(0.003, rel=0.05)
    np.testing.assert_array_equal(noisy, perform(motion, t_s, noise_m=0.003, seed=4)[0])
    assert not np.array_equal(noisy, perform(motion, t_s, noise_m=0.003, seed=5)[0])


def test_dropouts_hide_the_asked_fraction_alone_or_in_runs(motion):
    t_s = np.arange(20000) / 100.0
    positions, visible = perform(motion, t_s, dropout=0.1, seed=1)
    assert (~visible).mean() == pytest.approx(0.1, abs=0.01)
    assert np.isnan(positions[~visible]).all() and np.isfinite(positions[visible]).all()
    _, runs = perform(motion, t_s, dropout=0.1, dropout_run_frames=8, seed=1)
    assert (~runs).mean() == pytest.approx(0.1, abs=0.015)
    lost = ~runs[:, 0]
    starts = np.flatnonzero(lost[1:] & ~lost[:-1]) + 1
    ends = np.flatnonzero(~lost[1:] & lost[:-1]) + 1
    lengths = ends[: len(starts)] - starts[: len(ends)] if ends[0] > starts[0] else None
    assert lengths is not None and lengths.min() >= 8
    _, only_head = perform(motion, t_s, dropout=0.2, dropout_markers=["head"], seed=1)
    assert (~only_head[:, 0]).mean() == pytest.approx(0.2, abs=0.02)
    assert only_head[:, 1:].all()


def test_scrambled_clouds_hold_every_visible_marker_and_the_ghosts(motion):
    t_s = motion.times_s[:200]
    positions, visible = perform(motion, t_s, dropout=0.1, seed=2)
    scrambled = scramble(t_s, positions, visible, ghosts_per_frame=2, seed=3)
    assert len(scrambled.clouds) == len(t_s)
    orders = set()
    for k, (cloud, truth) in enumerate(zip(scrambled.clouds, scrambled.truth)):
        assert cloud.t_s == t_s[k] and len(cloud.points_m) == visible[k].sum() + 2
        assert (truth == -1).sum() == 2
        markers = truth >= 0
        np.testing.assert_array_equal(cloud.points_m[markers], positions[k, truth[markers]])
        assert sorted(truth[markers]) == list(np.flatnonzero(visible[k]))
        ghosts = cloud.points_m[~markers]
        seen = positions[k, visible[k]]
        assert (ghosts >= seen.min(axis=0) - 0.25 - 1e-9).all()
        assert (ghosts <= seen.max(axis=0) + 0.25 + 1e-9).all() and (ghosts[:, 1] >= 0).all()
        orders.add(tuple(truth))
    assert len(orders) > 50  # shuffled, not one fixed order


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_paced_source_delivers_samples_as_their_time_comes(motion):
    clock = FakeClock()
    source = SyntheticSource(motion.frames(0, 31), rate_hz=10.0, clock=clock)
    assert isinstance(source, MarkerSource)
    assert source.poll() == []  # not opened
    source.open()
    first = source.poll()
    assert [f.sequence for f in first] == [0]
    clock.now += 0.25
    assert [f.sequence for f in source.poll()] == [1, 2]
    assert source.poll() == []
    clock.now += 10.0
    rest = source.poll()
    assert isinstance(rest[0], MarkerFrame) and rest[-1].t_s == pytest.approx(0.5)
    assert source.finished and source.poll() == []


def test_fast_source_delivers_everything_or_in_chunks_and_clouds_when_asked(motion):
    clip = motion.frames(0, 60)
    fast = SyntheticSource(clip, rate_hz=clip.fps, paced=False, chunk=25)
    fast.open()
    sizes = []
    while not fast.finished:
        sizes.append(len(fast.poll()))
    assert sizes == [25, 25, 10]
    clouds = SyntheticSource(clip, rate_hz=clip.fps, paced=False, point_clouds=True,
                             ghosts_per_frame=1, noise_m=0.001)
    clouds.open()
    items = clouds.poll()
    assert len(items) == 60 and all(isinstance(item, PointCloud) for item in items)
    assert all(len(item.points_m) == 6 for item in items)
