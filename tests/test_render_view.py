"""The view the display reads: an immutable snapshot in which the ghosts reach the character at
their key posture's time, flashes sit on the judged joints, and the character faces the player
mirrored (or not) without the judge ever seeing it."""

from __future__ import annotations

import numpy as np
import pytest

from clonemotion.evaluate.judge import Tier
from clonemotion.kinematics.game import GAME_JOINTS
from clonemotion.render.view import (
    FLASH_S,
    GHOST_SLIDE_M_PER_S,
    FrameViewer,
    combo_of,
    ghost_offset_m,
)
from tests.render_scenes import scene_machine

PELVIS = GAME_JOINTS.index("pelvis")
RIGHT_HAND = GAME_JOINTS.index("right_hand")


@pytest.fixture(scope="module")
def playing(tmp_path_factory):
    return scene_machine(tmp_path_factory.mktemp("play"), "play", 12.0)


def test_the_view_is_read_only_and_leaves_the_game_as_it_was(playing):
    machine, now = playing
    before = machine.view(now)
    frames = machine.cabinet.session.frames
    view = FrameViewer().view(machine, now)
    assert machine.view(now) == before and machine.cabinet.session.frames == frames
    with pytest.raises(ValueError):
        view.dance.character_m[0, 0] = 1.0
    with pytest.raises(TypeError):
        view.screen["state"] = "attract"
    with pytest.raises(AttributeError):
        view.dance.combo = 3


def test_ghosts_slide_in_from_the_right_and_arrive_at_their_key_within_a_frame(playing):
    machine, now = playing
    viewer = FrameViewer()
    key = machine.cabinet.session.chart.upcoming(machine.dance(now).music_t_s + 0.5, 1)[0]
    rate_hz = 60.0
    play = machine.state
    # Host times at which the music reaches the key, a display frame apart, around it.
    zero = play.zero_host_s + machine.cabinet.setup.offset_ms / 1000.0
    host_at_key = zero + (key.t_s - play.music_start_s) / play.speed
    offsets = {}
    for k in range(-30, 1):
        host = host_at_key + k / rate_hz
        ghosts = [g for g in viewer.view(machine, host).dance.ghosts if g.t_s == key.t_s]
        offsets[k] = ghosts[0].offset_m if ghosts else None
    assert offsets[0] == pytest.approx(0.0, abs=1e-6)
    assert offsets[-1] == pytest.approx(GHOST_SLIDE_M_PER_S / rate_hz, rel=1e-3)
    assert all(offsets[k] > offsets[k + 1] for k in range(-30, 0))
    ghost = next(g for g in viewer.view(machine, host_at_key - 0.5).dance.ghosts
                 if g.t_s == key.t_s)
    still = ghost.joints_m - [ghost.offset_m, 0.0, 0.0]
    character = viewer.view(machine, host_at_key).dance.character_m
    assert np.abs(still - character).max() < 0.02  # the frozen pose is the key's posture


def test_ghost_offset_is_zero_at_its_time_and_never_negative():
    assert ghost_offset_m(0.0) == 0.0
    assert ghost_offset_m(-0.3) == 0.0
    assert ghost_offset_m(2.0) == pytest.approx(2 * GHOST_SLIDE_M_PER_S)


def test_mirror_reflects_the_dance_in_the_screen_plane_and_behind_does_not(playing):
    machine, now = playing
    mirror = FrameViewer("mirror").view(machine, now).dance
    behind = FrameViewer("behind").view(machine, now).dance
    assert mirror.mirrored and not behind.mirrored
    np.testing.assert_allclose(mirror.character_m[:, [0, 1]], behind.character_m[:, [0, 1]])
    np.testing.assert_allclose(mirror.character_m[:, 2], -behind.character_m[:, 2], atol=1e-6)
    # The dance's right hand (+X) stays on the screen's right either way.
    assert np.sign(mirror.character_m[RIGHT_HAND, 0] - mirror.character_m[PELVIS, 0]) == \
        np.sign(behind.character_m[RIGHT_HAND, 0] - behind.character_m[PELVIS, 0])
    # The judge is unaffected: the same flashes whatever the display does.
    assert [f.text for f in mirror.flashes] == [f.text for f in behind.flashes]


def test_the_avatar_lies_over_the_character_and_follows_the_player(playing):
    machine, now = playing
    dance = FrameViewer().view(machine, now).dance
    assert dance.avatar_m is not None and np.isfinite(dance.avatar_m).all()
    np.testing.assert_allclose(dance.avatar_m[PELVIS, [0, 2]], dance.character_m[PELVIS, [0, 2]],
                               atol=1e-6)
    # A close follower (0.1 s late): the whole body within a few centimetres on average.
    assert np.linalg.norm(dance.avatar_m - dance.character_m, axis=1).mean() < 0.12
    assert dance.markers_seen == (True,) * 5


def test_flashes_show_for_their_time_at_the_judged_joint(playing):
    machine, now = playing
    session = machine.cabinet.session
    window = session.settings.judge_window_s
    flash = session.flashes[-1]
    play = machine.state
    zero = play.zero_host_s + machine.cabinet.setup.offset_ms / 1000.0
    made = zero + (flash.t_s + window - play.music_start_s) / play.speed
    viewer = FrameViewer()
    shown = [m for m in viewer.view(machine, made + 0.1).dance.flashes
             if m.tier == flash.tier.title]
    assert shown and all(0.0 <= m.age_s <= FLASH_S for m in shown)
    assert {m.marker for m in shown} >= {flash.joint}
    mark = next(m for m in shown if m.marker == flash.joint)
    assert mark.colour == tuple(c / 255 for c in flash.tier.colour)
    assert not [m for m in viewer.view(machine, made + FLASH_S + 0.2).dance.flashes
                if m.marker == flash.joint and m.age_s > FLASH_S]


def test_combo_counts_keys_without_a_miss_and_skips_unseen_ones():
    class F:
        def __init__(self, t, tier):
            self.t_s, self.tier = t, tier

    flashes = [F(1, Tier.GOOD), F(2, Tier.MISS), F(3, Tier.PERFECT), F(3, Tier.OK),
               F(4, Tier.UNSEEN), F(5, Tier.GOOD)]
    assert combo_of(flashes) == 2
    assert combo_of([]) == 0


def test_results_view_has_the_advised_limbs_curves(tmp_path):
    machine, now = scene_machine(tmp_path, "results", 1.0)
    view = FrameViewer().view(machine, now)
    results = view.results
    assert view.state == "results" and results is not None
    assert results.limb is not None and len(results.t_s) == len(results.reference) > 100
    assert np.isfinite(results.reference).all()
    assert np.isfinite(results.player).mean() > 0.5
    assert view.screen["grade"] in "SABCDE"


def test_calibration_view_has_the_silhouette_and_the_players_markers(tmp_path):
    machine, now = scene_machine(tmp_path, "calibration", 0.5)
    view = FrameViewer().view(machine, now)
    assert view.calibration is not None and view.dance is None
    assert view.calibration.silhouette_m.shape == (len(GAME_JOINTS), 3)
    assert view.calibration.markers_m.shape == (5, 3) and all(view.calibration.markers_seen)
