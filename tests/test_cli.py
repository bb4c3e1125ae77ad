"""The clonemotion command line (clonemotion.cli), run in-process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from clonemotion.cli import main
from tests.test_bvh import ARM


@pytest.fixture()
def arm_file(tmp_path):
    path = tmp_path / "arm.bvh"
    path.write_text(ARM)
    return path


def test_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for command in ("motion", "config", "bench"):
        assert command in out


def test_console_script_module_runs():
    done = subprocess.run([sys.executable, "-m", "clonemotion", "--version"],
                          capture_output=True, text=True, check=True)
    assert done.stdout.startswith("clonemotion ")


def test_motion_info_prints_length_rate_and_joints(arm_file, capsys):
    assert main(["motion", "info", str(arm_file), "--unit", "cm"]) == 0
    out = capsys.readouterr().out
    assert "frames: 2 at 30 fps" in out
    assert "Arm [Xrotation Yrotation Zrotation]" in out
    assert "game skeleton: not mapped" in out  # an arm is no dancer: said, not a crash


def test_motion_info_of_a_broken_file_is_one_clear_line(tmp_path, capsys):
    broken = tmp_path / "broken.bvh"
    broken.write_text(ARM.replace("Frames: 2", "Frames: 3"))
    assert main(["motion", "info", str(broken)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"clonemotion: error: {broken}, line 20: ")
    assert err.count("\n") == 1


def test_bad_settings_file_stops_the_command(tmp_path, arm_file, capsys):
    settings = tmp_path / "bad.toml"
    settings.write_text("[motion]\nunit = 'furlong'\n")
    assert main(["--config", str(settings), "motion", "info", str(arm_file)]) == 1
    assert "motion.unit" in capsys.readouterr().err
    assert main(["config", "check", str(settings)]) == 1
    capsys.readouterr()
    assert main(["config", "check", str(tmp_path / "nosuch.toml")]) == 1
    error = capsys.readouterr().err
    assert "nosuch.toml: no such settings file; check the name" in error
    assert "--config" not in error  # the file was given to check, not as --config


def test_config_show_prints_every_setting_as_the_settings_file_writes_it(capsys):
    import tomllib

    from clonemotion.config import SETTINGS, load_config

    assert main(["config", "show"]) == 0
    out = capsys.readouterr().out
    assert 'motion.unit = "auto"' in out and "motion.game_fps = 60" in out
    assert "tracker.usb_vendor_id = 0x1209" in out and "display.fullscreen = false" in out
    shown = tomllib.loads(out)  # the lines are TOML: they can be pasted into config.toml
    settings = load_config(None)
    for setting in SETTINGS:
        section, key = setting.name.split(".", 1)
        assert shown[section][key] == settings[setting.name], setting.name


def test_map_option_must_be_a_pair(arm_file):
    with pytest.raises(SystemExit):
        main(["motion", "info", str(arm_file), "--map", "left_hand"])


def test_motion_info_of_the_bundled_wave_maps_onto_the_game_skeleton(capsys):
    from pathlib import Path

    wave = Path(__file__).resolve().parents[1] / "assets" / "motions" / "wave.bvh"
    assert main(["motion", "info", str(wave)]) == 0
    out = capsys.readouterr().out
    assert "frames: 121 at 30 fps" in out and "length: 4.00 s" in out
    assert "mapped with the 'game' rig" in out
    assert "the top of the head reaches 1.7" in out


def test_motion_convert_writes_the_game_skeleton_at_the_game_rate(tmp_path, capsys):
    from clonemotion.motion import RIGS, read_bvh, write_bvh
    from tests.test_rigs import dancing, renamed

    source = tmp_path / "cmu_style.bvh"
    write_bvh(source, renamed(dancing(frames=31), RIGS["cmu"]))
    output = tmp_path / "game.bvh"
    assert main(["motion", "convert", str(source), str(output), "--game", "--unit", "cm"]) == 0
    assert "wrote" in capsys.readouterr().out
    converted = read_bvh(output, unit="cm").motion
    assert converted.fps == 60.0 and converted.frame_count == 61
    assert "left_foot_end" in converted.skeleton.names


def test_person_caused_errors_are_one_line_not_a_traceback(arm_file, tmp_path, capsys):
    cases = [
        (["motion", "convert", str(arm_file), str(tmp_path / "no" / "out.bvh")],
         "does not exist"),
        (["motion", "convert", str(arm_file), str(tmp_path)], "it is a folder"),
        (["motion", "convert", str(arm_file), str(tmp_path / "o.bvh"), "--output-unit",
          "furlong"], "cannot write in unit 'furlong'"),
        (["motion", "convert", str(arm_file), str(tmp_path / "o.bvh"), "--fps", "100000"],
         "at most 1000"),
        (["motion", "info", str(arm_file), "--rig", "bandai"], "the 'bandai' rig cannot map"),
    ]
    for argv, phrase in cases:
        assert main(argv) == 1, argv
        err = capsys.readouterr().err
        assert err.startswith("clonemotion: error: ") and phrase in err, (argv, err)
        assert err.count("\n") == 1


def test_binary_junk_gives_a_short_message(tmp_path, capsys):
    junk = tmp_path / "junk.bvh"
    junk.write_bytes(b"\x00" * 5000)
    assert main(["motion", "info", str(junk)]) == 1
    assert len(capsys.readouterr().err) < 200


def test_output_survives_a_terminal_without_unicode():
    import os

    env = dict(os.environ, PYTHONIOENCODING="ascii")
    songs = Path(__file__).resolve().parents[1] / "songs"
    done = subprocess.run([sys.executable, "-m", "clonemotion", "songs", "--folder", str(songs),
                           "list"], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert "First Steps ? CloneMotion" in done.stdout


def test_ctrl_c_stops_a_command_with_one_line_not_a_traceback(monkeypatch, capsys):
    import clonemotion.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_plays_list", interrupted)
    try:
        assert main(["plays", "list"]) == 130
    except KeyboardInterrupt:  # not let through: it would stop the test run itself
        pytest.fail("Ctrl-C came out of the command as a traceback")
    assert capsys.readouterr().err == "clonemotion: stopped (Ctrl-C)\n"


def test_the_settings_file_may_be_named_after_the_command_too(tmp_path, capsys):
    settings = tmp_path / "venue.toml"
    settings.write_text('[motion]\ngame_fps = 50\n')
    for argv in (["--config", str(settings), "config", "show"],
                 ["config", "show", "--config", str(settings)],
                 ["config", "--config", str(settings), "show"]):
        assert main(argv) == 0
        out = capsys.readouterr().out
        assert f"# settings from {settings}" in out and "motion.game_fps = 50" in out
    assert main(["config", "show"]) == 0  # given nowhere: the default place
    assert "motion.game_fps = 60" in capsys.readouterr().out


def test_an_unknown_option_is_named_and_no_command_is_asked_for(capsys):
    with pytest.raises(SystemExit):
        main(["--bogus"])
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([])
    assert "give a COMMAND: clonemotion --help lists them" in capsys.readouterr().err
