"""Body files and the `clonemotion calibrate body` command (clonemotion.body.bodyfile)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from clonemotion.body import MarkerOffsets, Posture, calibrate, calibration_pose
from clonemotion.body.bodyfile import read_body, read_body_file, write_body_file
from clonemotion.cli import main
from clonemotion.errors import ConfigError, FileWriteError
from clonemotion.kinematics import Body
from clonemotion.tracking.frame import MarkerFrame

SONGS = Path(__file__).resolve().parents[1] / "songs"
TENNIS_MAP = ("head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,left_foot=LANK,"
              "right_foot=RANK")


def _calibration():
    body = dataclasses.replace(Body.from_stature(1.81), upper_arm_m=0.36)
    _, markers = calibration_pose(body, facing_rad=0.3)
    held = np.tile(markers, (100, 1, 1))
    held[:20, 4] = np.nan  # a partial hold: a note and a lower confidence
    return calibrate(np.arange(100) / 50, held)


def test_a_calibration_file_reads_back_as_written(tmp_path):
    calibration = _calibration()
    assert calibration.notes and calibration.confidence < 1
    path = tmp_path / "player.toml"
    write_body_file(path, calibration)
    again = read_body_file(path)
    for field in dataclasses.fields(Body):
        assert getattr(again.body, field.name) == pytest.approx(
            getattr(calibration.body, field.name), abs=1e-6)
    assert dataclasses.astuple(again.offsets) == pytest.approx(
        dataclasses.astuple(calibration.offsets), abs=1e-6)
    assert again.facing_rad == pytest.approx(calibration.facing_rad, abs=1e-5)
    assert again.confidence == pytest.approx(calibration.confidence, abs=1e-4)
    assert again.origin_m == pytest.approx(calibration.origin_m, abs=1e-6)
    assert again.notes == calibration.notes
    assert read_body(path) == again.body


def test_a_real_players_posture_is_kept_and_an_older_file_stands_as_the_game_skeleton(
        tmp_path):
    posture = Posture(pelvis_forward_m=0.051, shoulder_protraction_rad=0.4, joint_centres=True)
    calibration = dataclasses.replace(_calibration(), posture=posture)
    path = tmp_path / "player.toml"
    write_body_file(path, calibration)
    assert read_body_file(path).posture == posture
    # A calibration file written before postures existed: the game skeleton's posture.
    text = path.read_text()
    path.write_text(text[:text.index("[posture]")])
    assert read_body_file(path).posture == Posture()
    path.write_text(text.replace("joint_centres = true", "joint_centres = 1"))
    with pytest.raises(ConfigError, match="joint_centres must be true or false"):
        read_body_file(path)
    path.write_text(text.replace("shoulder_protraction_rad = 0.4", "shoulder_protraction_rad = 3"))
    with pytest.raises(ConfigError, match="posture shoulder_protraction"):
        read_body_file(path)


def test_a_plain_body_file_is_still_read_as_markers_on_the_joints(tmp_path):
    body = Body.from_stature(1.9)
    path = tmp_path / "player.toml"
    path.write_text("\n".join(f"{k} = {v}" for k, v in dataclasses.asdict(body).items()))
    calibration = read_body_file(path)
    assert calibration.body == body
    assert calibration.offsets == MarkerOffsets() and calibration.confidence == 1.0


@pytest.mark.parametrize("text, phrase", [
    ("upper_arm_m = 0.3\n", "missing"),
    ("[body]\nspine_m = 0.5\n", "[body] gives exactly"),
    ("nonsense = = 1", "cannot be read as TOML"),
    ("[body]\n" + "\n".join(f"{k} = {v}" for k, v in dataclasses.asdict(
        Body.from_stature(1.7)).items()) + "\n[markers]\nhand_along_m = 'far'\n",
     "must be a number"),
    ("[body]\n" + "\n".join(f"{f.name} = 0.3" for f in dataclasses.fields(Body)), "tall"),
    ("[body]\n" + "\n".join(f"{k} = {v}" for k, v in dataclasses.asdict(
        Body.from_stature(1.7)).items()) + "\n[calibration]\nconfidence = 3\n", "confidence"),
    ("[body]\n" + "\n".join(f"{k} = {v}" for k, v in dataclasses.asdict(
        Body.from_stature(1.7)).items()) + "\n[wheels]\ncount = 4\n", "unknown wheels"),
])
def test_a_bad_body_file_is_one_error_naming_it(tmp_path, text, phrase):
    path = tmp_path / "player.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=str(path)) as error:
        read_body_file(path)
    assert phrase in str(error.value)
    with pytest.raises(ConfigError, match="no such body file"):
        read_body_file(tmp_path / "nobody.toml")


def test_writing_a_body_file_replaces_the_old_one_whole(tmp_path):
    path = tmp_path / "player.toml"
    path.write_text("old")
    write_body_file(path, _calibration())
    assert read_body_file(path).stature_m > 1.7
    assert [p.name for p in tmp_path.iterdir()] == ["player.toml"]  # no temporary left
    with pytest.raises(FileWriteError, match="does not exist"):
        write_body_file(tmp_path / "missing" / "player.toml", _calibration())


def _write_take(path: Path, markers: np.ndarray, rate_hz: float = 50.0) -> None:
    from clonemotion.tracking.c3d import write_marker_c3d

    frames = [MarkerFrame(k / rate_hz, m, np.isfinite(m).all(axis=1))
              for k, m in enumerate(markers)]
    write_marker_c3d(path, frames, rate_hz)


def test_calibrate_body_writes_a_body_the_retargeting_accepts(tmp_path, capsys):
    truth = dataclasses.replace(Body.from_stature(1.62), forearm_m=0.26)
    _, markers = calibration_pose(truth, facing_rad=math.radians(20))
    take = tmp_path / "tpose.c3d"
    _write_take(take, np.tile(markers, (150, 1, 1)))
    out = tmp_path / "player.toml"
    assert main(["calibrate", "body", "--markers", str(take), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "a body 1.62 m tall" in printed and "facing 20°" in printed
    measured = read_body(out)  # the arm is measured whole, split by the ratios
    assert measured.upper_arm_m + measured.forearm_m == pytest.approx(
        truth.upper_arm_m + truth.forearm_m, rel=0.01)
    assert main(["retarget", "first-steps", "--folder", str(SONGS), "--body", str(out),
                 "--output", str(tmp_path / "out.bvh")]) == 0
    assert "first-steps on a body 1.62 m tall" in capsys.readouterr().out
    assert (tmp_path / "out.bvh").is_file()


def test_calibrate_body_refuses_a_pose_that_is_not_one_with_what_to_do(tmp_path, capsys):
    _, markers = calibration_pose(Body.from_stature(1.7), elevation_rad=0.1)
    take = tmp_path / "arms-down.c3d"
    _write_take(take, np.tile(markers, (150, 1, 1)))
    out = tmp_path / "player.toml"
    assert main(["calibrate", "body", "--markers", str(take), "--out", str(out)]) == 1
    assert "raise both arms to the sides" in capsys.readouterr().err
    assert not out.exists()
    assert main(["calibrate", "body", "--markers", str(take), "--out",
                 str(tmp_path / "nowhere" / "p.toml")]) == 1
    assert "existing folder" in capsys.readouterr().err


def test_calibrate_body_on_the_real_tennis_take(corpus, tmp_path, capsys):
    take = corpus / "c3d" / "kinematics_tennis_serve.c3d"
    if not take.is_file():
        pytest.skip(f"{take} is not in this copy of the corpus")
    out = tmp_path / "tennis.toml"
    command = ["calibrate", "body", "--markers", str(take), "--marker-map", TENNIS_MAP,
               "--up", "z", "--placement", "plug-in-gait", "--start-s", "0", "--hold-s",
               "1.5", "--out", str(out)]
    assert main(command) == 1  # the take starts with the arms down
    assert "raise both arms to the sides" in capsys.readouterr().err
    assert main(command + ["--standing"]) == 0
    calibration = read_body_file(out)
    assert 1.6 < calibration.stature_m < 1.75
    assert calibration.offsets.hand_along_m > 0.05
