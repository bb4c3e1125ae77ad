"""The ``clonemotion`` command: ``clonemotion --help`` lists the subcommands."""

from __future__ import annotations

import argparse
import errno
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from clonemotion import __version__
from clonemotion.config import (
    SETTINGS,
    config_path,
    load_config,
    usable_config,
    value_text,
    with_overrides,
)
from clonemotion.errors import (
    CalibrationError,
    CloneMotionError,
    ConfigError,
    SongError,
    SongWarning,
)
from clonemotion.runtime import tune_allocator


def _map_pair(text: str) -> tuple[str, str]:
    game_joint, separator, source_joint = text.partition("=")
    if not separator or not game_joint or not source_joint:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not GAME_JOINT=SOURCE_JOINT (e.g. left_hand=L_Wrist)")
    return game_joint.strip(), source_joint.strip()


def _add_motion_reading(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--unit", help="length unit of the file: auto, m, cm, mm, inch, cmu "
                        "or metres per unit (default: the motion.unit setting)")
    parser.add_argument("--drop-first-frame", action="store_true",
                        help="drop frame 0 (the T-pose that CMU BVH conversions add)")
    parser.add_argument("--rig", default="auto",
                        help="rig name table to map onto the game skeleton (default: auto)")
    parser.add_argument("--map", dest="joint_map", action="append", type=_map_pair, default=[],
                        metavar="GAME=SOURCE",
                        help="map a game joint to a source joint by name; repeat as needed")


def _config_after_the_command(parser: argparse.ArgumentParser, *, top: bool = True) -> None:
    """Let ``--config`` come after the command as well (``clonemotion songs list --config
    x.toml``, ``clonemotion songs --config x.toml list``): each command takes it too, and
    leaves the one given before it alone when it is not given again."""
    if not top:
        parser.add_argument("--config", default=argparse.SUPPRESS,
                            help="settings file (as before the command)")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                _config_after_the_command(sub, top=False)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="clonemotion", description="CloneMotion, an arcade dance game: tools for "
        "operators and developers.")
    parser.add_argument("--version", action="version", version=f"clonemotion {__version__}")
    parser.add_argument("--config", help="settings file (default: $CLONEMOTION_CONFIG or "
                        "./config.toml)")
    # not required here, so that an unknown option is named as that (main asks for a command)
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    motion = commands.add_parser("motion", help="inspect and convert motion files (BVH)")
    motion_commands = motion.add_subparsers(dest="motion_command", metavar="ACTION",
                                            required=True)
    info = motion_commands.add_parser(
        "info", help="load a BVH, map it onto the game skeleton, print what it holds")
    info.add_argument("file", type=Path, help="the BVH file")
    _add_motion_reading(info)
    info.set_defaults(handler=_motion_info)

    convert = motion_commands.add_parser(
        "convert", help="write a BVH again: onto the game skeleton, at another frame rate")
    convert.add_argument("file", type=Path, help="the BVH file to read")
    convert.add_argument("output", type=Path, help="the BVH file to write")
    _add_motion_reading(convert)
    convert.add_argument("--game", action="store_true",
                         help="write the motion mapped onto the game skeleton")
    convert.add_argument("--fps", type=float,
                         help="resample to this frame rate (with --game: default "
                         "motion.game_fps)")
    convert.add_argument("--output-unit", default="cm",
                         help="length unit to write: m, cm, mm, inch, cmu (default: cm)")
    convert.set_defaults(handler=_motion_convert)

    config = commands.add_parser("config", help="show or check the settings")
    config_commands = config.add_subparsers(dest="config_command", metavar="ACTION",
                                            required=True)
    show = config_commands.add_parser("show", help="print every setting in effect")
    show.set_defaults(handler=_config_show)
    check = config_commands.add_parser("check", help="check a settings file")
    check.add_argument("file", nargs="?", type=Path, help="default: the file that applies")
    check.set_defaults(handler=_config_check)

    songs = commands.add_parser("songs", help="the song library: list, check, add, import")
    songs.add_argument("--folder", type=Path,
                       help="the songs folder (default: the songs.folder setting)")
    # --folder is accepted after the action too (`songs list --folder DIR`).
    in_folder = argparse.ArgumentParser(add_help=False)
    in_folder.add_argument("--folder", type=Path, default=argparse.SUPPRESS,
                           help="the songs folder (default: the songs.folder setting)")
    song_commands = songs.add_subparsers(dest="songs_command", metavar="ACTION", required=True)

    def action(name: str, text: str) -> argparse.ArgumentParser:
        return song_commands.add_parser(name, parents=[in_folder], help=text)

    action("list", "the songs the cabinet offers, in order").set_defaults(
        handler=_songs_list)
    show_song = action("show", "everything about one song")
    show_song.add_argument("id")
    show_song.set_defaults(handler=_songs_show)
    add = action("add", "copy a song folder (e.g. from a USB stick) "
                                   "into the library and list it")
    add.add_argument("path", type=Path)
    add.set_defaults(handler=_songs_add)
    for name, handler, text in (("remove", _songs_remove, "take a song off the list and "
                                 "delete its folder"),
                                ("enable", _songs_enable, "offer a listed song"),
                                ("disable", _songs_disable, "keep a song but stop offering it")):
        edit = action(name, text)
        edit.add_argument("id")
        edit.set_defaults(handler=handler)
    move = action("move", "move a song to a place in the list (1 = "
                                    "first)")
    move.add_argument("id")
    move.add_argument("position", type=int)
    move.set_defaults(handler=_songs_move)
    action("check", "check every song; exits 1 on any error"
                             ).set_defaults(handler=_songs_check)
    build = action("build", "compile choreo.toml and render music.toml of songs that carry them")
    build.add_argument("ids", nargs="*", help="songs to build (default: every song with a "
                       "recipe)")
    build.set_defaults(handler=_songs_build)
    imported = action("import-bvh", "turn any BVH into a song package")
    imported.add_argument("file", type=Path, help="the BVH file (a CMU dance, a Blender export)")
    imported.add_argument("--title", required=True, help="the song's title, as players see it")
    imported.add_argument("--artist", default="unknown", help="who made the dance or music")
    imported.add_argument("--music", type=Path, help="music file (default: a click track)")
    imported.add_argument("--bpm", type=float, help="tempo (default: found in the motion)")
    imported.add_argument("--id", dest="song_id", help="song id (default: from the title)")
    _add_motion_reading(imported)
    imported.set_defaults(handler=_songs_import)

    calibrate = commands.add_parser("calibrate", help="measure a player (body size, marker "
                                    "offsets, facing) from a recording, or the tracking "
                                    "cameras")
    calibrate_commands = calibrate.add_subparsers(dest="calibrate_command", metavar="ACTION",
                                                  required=True)
    calibrate_body = calibrate_commands.add_parser(
        "body", help="a body file from a held T-pose (or A-pose) in a C3D take; `retarget "
        "--body` reads it")
    calibrate_body.add_argument("--markers", type=Path, required=True,
                                help="the C3D take of the five markers")
    calibrate_body.add_argument("--marker-map", help="which labels make each marker, e.g. "
                                "head=LFHD+RFHD+LBHD+RBHD,left_hand=LFIN,right_hand=RFIN,"
                                "left_foot=LANK,right_foot=RANK (default: the file has "
                                "labels head, left_hand, ...); or a file holding that")
    calibrate_body.add_argument("--up", choices=("y", "z"),
                                help="the file's up axis (default: detected)")
    calibrate_body.add_argument("--start-s", type=float,
                                help="where the hold starts in the take (default: its "
                                "stillest stretch)")
    calibrate_body.add_argument("--hold-s", type=float, default=2.0,
                                help="how long the pose is held (default: 2 s)")
    calibrate_body.add_argument("--placement", default="joints",
                                help="where the markers are worn: joints (on the joints, the "
                                "default) or plug-in-gait (head markers, fingers, ankle bones)")
    calibrate_body.add_argument("--standing", action="store_true",
                                help="accept a player standing with the arms down (the arms "
                                "then follow the height)")
    calibrate_body.add_argument("--out", type=Path, required=True,
                                help="the body file to write (TOML)")
    calibrate_body.set_defaults(handler=_calibrate_body)
    calibrate_cameras = calibrate_commands.add_parser(
        "cameras", help="the tracking cameras' lenses and places from a ChArUco board: shown "
        "at many angles, then laid on the floor; writes the camera calibration file")
    calibrate_cameras.add_argument(
        "--camera", dest="cameras", action="append", type=_camera_pair, required=True,
        metavar="NAME=SOURCE", help="a camera and where its pictures of the board at many "
        "angles come from: a camera index (0), a device (/dev/video0), a video file or a "
        "folder of pictures; repeat for each camera")
    calibrate_cameras.add_argument(
        "--floor", dest="floors", action="append", type=_camera_pair, default=[],
        metavar="NAME=SOURCE", help="where a camera's pictures of the board lying on the floor "
        "come from (default: the live camera itself, after a prompt; needed for recordings)")
    calibrate_cameras.add_argument("--out", type=Path, help="the calibration file to write "
                                   "(default: the camera.calibration_file setting)")
    calibrate_cameras.add_argument("--views", type=int, default=20, help="views of the board "
                                   "a live camera collects for its lens (default: 20)")
    calibrate_cameras.add_argument("--every", type=int, default=1, help="of a video or live "
                                   "camera, look at one picture in so many (default: 1)")
    calibrate_cameras.add_argument("--board-at", type=_floor_point, default=(0.0, 0.0),
                                   metavar="X,Z", help="where the centre of the board on the "
                                   "floor is in the world, metres (default 0,0: where the "
                                   "player stands)")
    calibrate_cameras.add_argument("--max-error", type=float, help="largest reprojection "
                                   "error accepted, px (default: camera.max_reprojection_px)")
    calibrate_cameras.set_defaults(handler=_calibrate_cameras)
    calibrate_board = calibrate_commands.add_parser(
        "board", help="write the ChArUco board of `calibrate cameras` as a picture to print "
        "(its sizes: the camera.board_square_m and board_marker_m settings)")
    calibrate_board.add_argument("--out", type=Path, required=True,
                                 help="the PNG file to write")
    calibrate_board.add_argument("--dpi", type=int, default=150,
                                 help="printer dots per inch (default: 150)")
    calibrate_board.set_defaults(handler=_calibrate_board)

    retarget = commands.add_parser(
        "retarget", help="a song's dance on a player's body, its contacts kept")
    retarget.add_argument("song", help="the song's id (in the songs folder) or its folder")
    who = retarget.add_mutually_exclusive_group(required=True)
    who.add_argument("--height", type=float, help="the player's height in metres")
    who.add_argument("--body", type=Path, help="a TOML file of segment lengths in metres "
                     "(the fields of clonemotion.kinematics.Body), or a body file from "
                     "`clonemotion calibrate body`")
    retarget.add_argument("--output", type=Path,
                          help="the BVH to write (default: SONG-HEIGHTm.bvh here)")
    retarget.add_argument("--folder", type=Path, help="the songs folder (default: the "
                          "songs.folder setting)")
    retarget.set_defaults(handler=_retarget)

    replay = commands.add_parser(
        "replay", help="play a recording through the game as fast as the CPU allows: score, "
        "grade, advice")
    source = replay.add_mutually_exclusive_group(required=True)
    source.add_argument("--play", type=Path, help="a recorded play (a folder in plays/): "
                        "replay it and check that the result is the one it showed")
    source.add_argument("--markers", type=Path, help="a C3D recording of the five markers")
    replay.add_argument("--song", help="the song danced in the --markers recording: its id "
                        "(in the songs folder) or its folder")
    replay.add_argument("--marker-map", help="which labels make each marker, as for `calibrate "
                        "body` (default: the file has labels head, left_hand, ...)")
    replay.add_argument("--up", choices=("y", "z"), help="the file's up axis (default: "
                        "detected)")
    replay.add_argument("--start-s", type=float, default=0.0,
                        help="the music time of the recording's first frame (default: 0)")
    player = replay.add_mutually_exclusive_group()
    player.add_argument("--height", type=float, help="the player's height in metres")
    player.add_argument("--body", type=Path, help="the player's body file (from `clonemotion "
                        "calibrate body`)")
    player.add_argument("--calibrate-from-start", action="store_true",
                        help="measure the player from the recording's first two seconds")
    replay.add_argument("--placement", default="joints", help="with --calibrate-from-start: "
                        "where the markers are worn, joints or plug-in-gait")
    replay.add_argument("--json", type=Path, help="also write the result to this JSON file")
    replay.add_argument("--folder", type=Path, help="the songs folder (default: the "
                        "songs.folder setting)")
    film = replay.add_mutually_exclusive_group()
    film.add_argument("--frames", type=Path, help="also film the play: the pictures the "
                      "cabinet shows, as numbered PNG files in this folder")
    film.add_argument("--video", type=Path, help="also film the play into this video file "
                      "(.mp4 or .avi)")
    replay.add_argument("--fps", type=float, default=30.0, help="pictures a second of the film "
                        "(default 30)")
    replay.add_argument("--size", help="the film's picture size, WIDTHxHEIGHT (default: "
                        "display.width x display.height)")
    replay.set_defaults(handler=_replay)

    play = commands.add_parser("play", help="run the cabinet: attract loop, coins, songs, "
                               "results, operator menu")
    play.add_argument("--headless", action="store_true", help="no window, no sound: the "
                      "cabinet on a simulated clock, as fast as the CPU allows")
    play.add_argument("--script", type=Path, help="the buttons to press, the dancers to play "
                      "and (in the window) the screenshots to take, in order (see "
                      "examples/evening.toml); needed with --headless")
    play.add_argument("--epoch", help="with --headless: the wall-clock time the script starts "
                      "at, ISO 8601 (default 2026-01-02T18:00:00+00:00), for the bookkeeping")
    play.set_defaults(handler=_play)

    plays = commands.add_parser("plays", help="the recorded plays: list them, or clear them")
    plays_commands = plays.add_subparsers(dest="plays_command", metavar="ACTION", required=True)
    plays_commands.add_parser("list", help="every recorded play, oldest first").set_defaults(
        handler=_plays_list)
    clear = plays_commands.add_parser("clear", help="delete every recorded play")
    clear.add_argument("--yes", action="store_true", help="really delete them")
    clear.set_defaults(handler=_plays_clear)

    record = commands.add_parser("record", help="record what the tracker delivers as a C3D "
                                 "file of the five markers")
    record.add_argument("--out", type=Path, required=True, help="the C3D file to write")
    record.add_argument("--seconds", type=float,
                        help="stop after this many seconds (default: at Ctrl-C)")
    record.add_argument("--source", help="auto, usb, natnet, camera, replay or synthetic "
                        "(default: the tracker.source setting)")
    record.add_argument("--song", help="the song the synthetic source dances (its id in the "
                        "songs folder, or its folder)")
    record.add_argument("--height", type=float, help="with --song: the synthetic dancer's "
                        "height in metres, the song's dance retargeted onto that body as the "
                        "game does (default: the dance at its own size, said at the start)")
    record.add_argument("--folder", type=Path, help="the songs folder (default: the "
                        "songs.folder setting)")
    record.set_defaults(handler=_record)

    doctor = commands.add_parser("doctor", help="list the trackers, cameras and audio outputs "
                                 "this computer sees, and the tracker settings")
    doctor.set_defaults(handler=_doctor)

    bench = commands.add_parser("bench", help="run the benchmarks (name: value unit lines)")
    bench.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    bench.add_argument("--corpus", type=Path, help="the real-data corpus folder (default: "
                       "$CLONEMOTION_CORPUS or ../shared/corpus)")
    bench.set_defaults(handler=_bench)
    _config_after_the_command(parser)
    return parser


def _read(args: argparse.Namespace):
    from clonemotion.motion import read_bvh

    return read_bvh(args.file, unit=_unit(args), drop_first_frame=args.drop_first_frame)


def _unit(args: argparse.Namespace) -> str | float:
    """--unit, else the motion.unit setting; a number is metres per unit."""
    unit = args.unit if args.unit is not None else args.settings["motion.unit"]
    try:
        return float(unit)
    except ValueError:
        return unit


def _mapped(args: argparse.Namespace, motion):
    from clonemotion.motion import map_to_game

    rig = dict(args.joint_map) if args.joint_map else args.rig
    return map_to_game(motion, rig)


def _motion_info(args: argparse.Namespace) -> int:
    from clonemotion.errors import SkeletonMappingError

    bvh = _read(args)
    motion = bvh.motion
    skeleton = motion.skeleton
    ends = int(skeleton.is_end.sum())
    print(f"file: {args.file}")
    guessed = " (guessed from the body's size)" if bvh.unit_guessed else ""
    print(f"unit: {bvh.unit}{guessed}, {bvh.unit_m:.6g} m per unit")
    dropped = ", frame 0 dropped" if bvh.dropped_first_frame else ""
    print(f"frames: {motion.frame_count} at {motion.fps:.6g} fps{dropped}")
    print(f"length: {motion.duration_s:.2f} s")
    print(f"joints: {skeleton.joint_count - ends} with {sum(map(len, bvh.channels))} channels, "
          f"{ends} end sites")
    print("hierarchy:")
    depth = [0] * skeleton.joint_count
    for joint in range(skeleton.joint_count):
        if joint:
            depth[joint] = depth[skeleton.parents[joint]] + 1
        channels = " ".join(bvh.channels[joint]) if bvh.channels[joint] else "end site"
        print(f"  {'  ' * depth[joint]}{skeleton.names[joint]} [{channels}]")
    try:
        mapped = _mapped(args, motion)
    except SkeletonMappingError as error:
        if args.joint_map or args.rig != "auto":  # asked for by name: a failure is an error
            raise
        print(f"game skeleton: not mapped: {error}")
        return 0
    game = mapped.motion
    worst = max(mapped.error_rms_m, key=mapped.error_rms_m.get)
    print(f"game skeleton: mapped with the {mapped.rig!r} rig; distance from the source "
          f"joints: largest {mapped.error_max_m * 100:.1f} cm, worst joint {worst} "
          f"({mapped.error_rms_m[worst] * 100:.1f} cm rms)")
    if mapped.extended:
        print(f"  extended along their bones (missing or zero length in the file): "
              f"{', '.join(mapped.extended)}")
    heights = game.positions_m[..., 1]
    print(f"  the top of the head reaches {heights[:, 5].max():.2f} m; "
          f"the pelvis moves between {heights[:, 0].min():.2f} and {heights[:, 0].max():.2f} m")
    print("  source joints: " + ", ".join(f"{g}={s}" for g, s in mapped.source_joints.items()))
    return 0


def _motion_convert(args: argparse.Namespace) -> int:
    from clonemotion.motion import write_bvh

    bvh = _read(args)
    motion, channels = bvh.motion, bvh.channels
    if args.game:
        motion, channels = _mapped(args, motion).motion, None
    fps = args.fps if args.fps is not None else (args.settings["motion.game_fps"]
                                                 if args.game else None)
    if fps is not None:
        motion = motion.resampled(fps)
    write_bvh(args.output, motion, unit=args.output_unit, channels=channels)
    ends = int(motion.skeleton.is_end.sum())
    print(f"wrote {args.output}: {motion.frame_count} frames at {motion.fps:.6g} fps, "
          f"{motion.skeleton.joint_count - ends} joints and {ends} end sites")
    return 0


def _config_show(args: argparse.Namespace) -> int:
    source = args.settings.source or "defaults (no config.toml found)"
    print(f"# settings from {source}")
    for setting in SETTINGS:
        print(f"{setting.name} = {value_text(setting.name, args.settings[setting.name])}  "
              f"# {setting.help}")
    return 0


def _config_check(args: argparse.Namespace) -> int:
    path = args.file if args.file is not None else config_path(args.config)
    if path is None:
        print("no settings file applies; the defaults are used")
        return 0
    if args.file is not None and not Path(args.file).is_file():
        raise ConfigError(f"{args.file}: no such settings file; check the name")
    load_config(path)
    print(f"{path}: ok")
    return 0


def _songs_folder(args: argparse.Namespace) -> Path:
    folder = args.folder if args.folder is not None else args.settings.path("songs.folder")
    if not folder.is_dir():
        source = ("--folder" if args.folder is not None else
                  f"songs.folder in {args.settings.source}" if args.settings.source else
                  "songs.folder (default 'songs', from the current folder)")
        raise SongError(folder, f"the songs folder does not exist (it comes from {source})",
                        hint="run from the repository root, or give --folder DIR")
    return folder


def _song_folder(args: argparse.Namespace, song_id: str) -> Path:
    from clonemotion.songs import SONG_FILE

    folder = _songs_folder(args)
    if not (folder / song_id / SONG_FILE).is_file():
        known = sorted(p.name for p in folder.iterdir() if (p / SONG_FILE).is_file())
        raise SongError(None, f"no song {song_id!r} in {folder}",
                        hint=f"songs there: {', '.join(known) or 'none'}")
    return folder / song_id


def _progress(message: str) -> None:
    print(f"  {message}", file=sys.stderr, flush=True)


def _songs_list(args: argparse.Namespace) -> int:
    from clonemotion.songs import SongList, load_song

    folder = _songs_folder(args)
    songs = SongList.load(folder)
    if not songs.entries:
        print(f"no songs listed in {songs.path}"
              + ("" if songs.path.exists() else " (the file does not exist yet)"))
    for number, entry in enumerate(songs.entries, start=1):
        try:
            song = load_song(folder / entry.id, check_media=False)
            about = f"{song.title} — {song.artist}, {song.bpm:g} bpm, difficulty {song.difficulty}"
        except CloneMotionError as error:
            about = f"BROKEN: {error}"
        state = "" if entry.enabled else "  (disabled)"
        print(f"{number:2d}. {entry.id}: {about}{state}")
    unlisted = sorted(p.name for p in folder.iterdir()
                      if (p / "song.toml").is_file() and p.name not in songs.ids())
    if unlisted:
        print(f"not listed (the cabinet does not offer them): {', '.join(unlisted)}")
    if songs.entries:
        print("(from each song.toml; `clonemotion songs check` also reads the music and motion)")
    return 0


def _songs_show(args: argparse.Namespace) -> int:
    from clonemotion.songs import load_song

    song = load_song(_song_folder(args, args.id))
    print(f"{song.id}: {song.title} — {song.artist}")
    print(f"  tempo {song.bpm:g} bpm, difficulty {song.difficulty}, motion starts at "
          f"{song.offset_s:g} s of music")
    print(f"  music {song.music_file.name} ({song.music_duration_s:.1f} s), motion "
          f"{song.motion_file.name} ({song.motion_duration_s:.1f} s)")
    print(f"  preview {song.preview_start_s:g} s for {song.preview_length_s:g} s")
    for part in ("music", "choreography"):
        print(f"  {part}: {song.credits[part]} (licence: {song.licence[part]})")
    for label in song.labels:
        print(f"  move {label.name!r}: {label.start_s:g}–{label.end_s:g} s")
    for note in song.warnings:
        print(f"  warning: {note}")
    return 0


def _songs_add(args: argparse.Namespace) -> int:
    from clonemotion.songs.operator import add_song

    song = add_song(args.path, _songs_folder(args),
                    max_file_mb=args.settings["songs.max_file_mb"], progress=_progress)
    print(f"added {song.id}: {song.title}")
    for note in song.warnings:
        print(f"  warning: {note}")
    return 0


def _edit_list(args: argparse.Namespace, edit) -> int:
    from clonemotion.songs import SongList

    songs = SongList.load(_songs_folder(args))
    edit(songs)
    songs.save()
    return 0


def _songs_remove(args: argparse.Namespace) -> int:
    from clonemotion.songs.operator import remove_song

    remove_song(_songs_folder(args), args.id)
    print(f"removed {args.id}")
    return 0


def _songs_enable(args: argparse.Namespace) -> int:
    return _edit_list(args, lambda songs: songs.set_enabled(args.id, True))


def _songs_disable(args: argparse.Namespace) -> int:
    return _edit_list(args, lambda songs: songs.set_enabled(args.id, False))


def _songs_move(args: argparse.Namespace) -> int:
    return _edit_list(args, lambda songs: songs.move(args.id, args.position))


def _songs_check(args: argparse.Namespace) -> int:
    from clonemotion.songs.operator import check_songs

    results = check_songs(_songs_folder(args), progress=_progress)
    for result in results:
        if result.error:
            print(f"{result.song_id}: ERROR {result.error}")
        else:
            warned = f" ({len(result.song.warnings)} warnings)" if result.song.warnings else ""
            print(f"{result.song_id}: ok{warned}")
            for note in result.song.warnings:
                print(f"  warning: {note}")
    failed = sum(1 for r in results if r.error)
    print(f"{len(results) - failed} songs ok, {failed} with errors")
    return 1 if failed else 0


def _songs_build(args: argparse.Namespace) -> int:
    from clonemotion.songs.operator import CHOREOGRAPHY_FILE, MUSIC_RECIPE_FILE, build_song

    folder = _songs_folder(args)
    ids = args.ids or sorted(p.name for p in folder.iterdir()
                             if (p / CHOREOGRAPHY_FILE).is_file()
                             or (p / MUSIC_RECIPE_FILE).is_file())
    for song_id in ids:
        song = build_song(_song_folder(args, song_id), progress=_progress)
        print(f"built {song.id}: {song.motion_duration_s:.1f} s of dance, "
              f"{song.music_duration_s:.1f} s of music")
    return 0


def _songs_import(args: argparse.Namespace) -> int:
    from clonemotion.songs.operator import import_bvh

    song = import_bvh(args.file, _songs_folder(args), title=args.title, music=args.music,
                      bpm=args.bpm, song_id=args.song_id, artist=args.artist,
                      unit=_unit(args), drop_first_frame=args.drop_first_frame,
                      fps=args.settings["motion.game_fps"], progress=_progress,
                      rig=dict(args.joint_map) if args.joint_map else args.rig)
    print(f"imported {song.id}: {song.title}, {song.bpm:.1f} bpm, "
          f"{song.motion_duration_s:.1f} s")
    return 0


MIN_REPLAY_HZ = 20


def _read_body(path: Path):
    from clonemotion.body.bodyfile import read_body

    return read_body(path)


def _calibrate_body(args: argparse.Namespace) -> int:
    import math

    from clonemotion.body import calibrate
    from clonemotion.body.bodyfile import write_body_file
    from clonemotion.tracking.c3d import read_marker_c3d

    if args.out.is_dir() or not args.out.parent.is_dir():
        raise ConfigError(f"--out {args.out}: name a file in an existing folder")
    marker_map = args.marker_map
    if marker_map is not None and Path(marker_map).is_file():
        marker_map = Path(marker_map).read_text(encoding="utf-8").strip()
    recording = read_marker_c3d(args.markers, marker_map, args.up)
    try:
        calibration = calibrate(recording.t_s, recording.positions_m, recording.visible,
                                placement=args.placement, start_s=args.start_s,
                                hold_s=args.hold_s, standing=args.standing)
    except CalibrationError as error:
        hints = [] if args.standing else ["--standing accepts a player with the arms down"]
        if args.start_s is None:
            hints.append("--start-s says where in the take the pose is held")
        if args.up is not None:
            hints.append("check --up (or leave it out: it is detected)")
        raise CalibrationError(f"{args.markers}: {error}"
                               + (f" ({'; '.join(hints)})" if hints else "")) from None
    write_body_file(args.out, calibration)
    print(f"wrote {args.out}: a body {calibration.stature_m:.2f} m tall, arm span "
          f"{calibration.arm_span_m:.2f} m, legs {calibration.leg_length_m:.2f} m, facing "
          f"{math.degrees(calibration.facing_rad):.0f}° from -Z, confidence "
          f"{calibration.confidence:.0%}")
    for note in calibration.notes:
        print(f"  note: {note}")
    return 0


def _camera_pair(text: str) -> tuple[str, str]:
    name, separator, source = text.partition("=")
    if not separator or not name.strip() or not source.strip():
        raise argparse.ArgumentTypeError(
            f"{text!r} is not NAME=SOURCE (e.g. left=0, left=/dev/video0, left=recordings/left)")
    return name.strip(), source.strip()


def _floor_point(text: str) -> tuple[float, float]:
    try:
        x, z = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Z in metres (e.g. 0,-1.2)"
                                         ) from None
    return x, z


def _calibrate_cameras(args: argparse.Namespace) -> int:
    from clonemotion.tracking.camera_calibration import (
        CalibratedCamera,
        write_camera_calibration,
    )
    from clonemotion.tracking.charuco import (
        BoardSpec,
        CalibrationPlan,
        CameraRequest,
        calibrate_lens,
        is_live,
        place_on_floor,
        source_of,
    )

    out = args.out or args.settings.path("camera.calibration_file")
    if out.is_dir() or not out.parent.is_dir():
        raise ConfigError(f"--out {out}: name a file in an existing folder")
    names = [name for name, _ in args.cameras]
    if len(set(names)) != len(names):
        raise ConfigError(f"--camera names must differ: {', '.join(names)}")
    floors = dict(args.floors)
    unknown = sorted(set(floors) - set(names))
    if unknown:
        raise ConfigError(f"--floor names camera(s) {', '.join(unknown)} that no --camera "
                          "gives")
    if args.views < 8 or args.every < 1:
        raise ConfigError("--views must be 8 or more and --every 1 or more")
    requests = []
    for name, text in [*args.cameras, *args.floors]:
        if not is_live(source_of(text)) and not Path(text).exists():
            raise ConfigError(f"camera {name}: {text}: no such camera, video file or folder"
                              " of pictures; give a camera index (0), a /dev/video device or "
                              "a recording that exists")
    for name, text in args.cameras:
        source = source_of(text)
        floor = source_of(floors[name]) if name in floors else source
        if name not in floors and not is_live(source):
            raise ConfigError(f"camera {name}: {text} is a recording; give its pictures of "
                              f"the board on the floor with --floor {name}=SOURCE")
        requests.append(CameraRequest(name, source, floor))
    max_error = args.max_error if args.max_error is not None else \
        args.settings["camera.max_reprojection_px"]
    plan = CalibrationPlan(BoardSpec.from_config(args.settings), max_error_px=max_error,
                           views=args.views, every=args.every, board_at_m=args.board_at)
    width_m, height_m = plan.board.size_m
    print(f"ChArUco board {plan.board.squares[0]} x {plan.board.squares[1]} squares of "
          f"{plan.board.square_m * 1000:g} mm ({width_m * 1000:.0f} x {height_m * 1000:.0f} mm),"
          f" DICT_4X4_50 markers of {plan.board.marker_m * 1000:g} mm")
    lenses = []
    for request in requests:
        if is_live(request.source):
            print(f"{request.name}: show the board to camera {request.source} at many angles "
                  "and distances, tilted, in every part of the picture, holding it still for "
                  "each view ...", flush=True)
        lenses.append(calibrate_lens(request, plan))
    if any(is_live(request.floor_source) for request in requests):
        print("Now lay the board flat on the floor, printed side up, its top edge toward the "
              "screen, where every camera sees it whole"
              + (f", its centre at x {args.board_at[0]:g}, z {args.board_at[1]:g} m"
                 if args.board_at != (0.0, 0.0) else ", its centre where the player stands")
              + "; then press Enter.", flush=True)
        try:
            input()
        except EOFError:
            raise ConfigError("no answer on the terminal (press Enter when the board is on "
                              "the floor), or give recordings with --floor") from None
    from datetime import UTC, datetime

    now = datetime.now(UTC).replace(microsecond=0)
    calibrated = []
    for request, lens in zip(requests, lenses):
        model, pose = place_on_floor(request, lens, plan)
        calibrated.append(CalibratedCamera(model, request.source, lens.rms_px, pose.rms_px,
                                           lens.views, now))
    write_camera_calibration(out, calibrated, plan.board, now)
    print(f"wrote {out}: {len(calibrated)} camera{'s' if len(calibrated) > 1 else ''} "
          f"({', '.join(names)})")
    return 0


def _calibrate_board(args: argparse.Namespace) -> int:
    import cv2

    from clonemotion.atomicfile import write_atomic
    from clonemotion.tracking.charuco import BoardSpec, board_image

    if args.out.is_dir() or not args.out.parent.is_dir():
        raise ConfigError(f"--out {args.out}: name a file in an existing folder")
    if not 50 <= args.dpi <= 1200:
        raise ConfigError(f"--dpi {args.dpi}: give 50 to 1200 dots per inch")
    board = BoardSpec.from_config(args.settings)
    image = board_image(board, args.dpi / 0.0254, margin_m=board.square_m / 2)
    ok, png = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise ConfigError(f"--out {args.out}: the picture could not be encoded as PNG")
    write_atomic(args.out, png.tobytes())
    width_m, height_m = board.size_m
    print(f"wrote {args.out}: {image.shape[1]} x {image.shape[0]} px at {args.dpi} dpi; print "
          f"it at 100 % (the squares {board.square_m * 1000:g} mm, the board "
          f"{width_m * 1000:.0f} x {height_m * 1000:.0f} mm), glue it flat, measure a square "
          "and set camera.board_square_m and board_marker_m to what you measure")
    return 0


def _retarget(args: argparse.Namespace) -> int:
    from clonemotion.kinematics import Body
    from clonemotion.motion import write_bvh
    from clonemotion.retarget import retarget
    from clonemotion.songs import load_song
    from clonemotion.songs.derived import reference_motion, song_contacts

    folder = Path(args.song) if Path(args.song).is_dir() else _song_folder(args, args.song)
    song = load_song(folder, check_media=False)
    body = Body.from_stature(args.height) if args.body is None else _read_body(args.body)
    reference = reference_motion(song)
    result = retarget(reference, body, song_contacts(song, reference))
    output = args.output or Path(f"{song.id}-{body.stature_m:.2f}m.bvh")
    write_bvh(output, result.motion)
    unmet = [(contact, miss) for contact, miss, met, left in zip(
        result.contacts, result.misses_m, result.met, result.superseded) if not met and not left]
    given_up = sum(not met and left for met, left in zip(result.met, result.superseded))
    print(f"{song.id} on a body {body.stature_m:.2f} m tall: {sum(result.met)} of "
          f"{len(result.contacts)} contacts met (within 5 mm)"
          + (f", {len(unmet)} not met" if unmet else "")
          + (f", {given_up} not met because another contact held the same limbs"
             if given_up else "") + f"; wrote {output}")
    for contact, miss in unmet:
        start_s, end_s = contact.times_s(reference.fps)
        print(f"  not met: {contact.part} on {contact.other} at {start_s:.2f}-{end_s:.2f} s, "
              f"{miss * 100:.1f} cm off")
    return 0


def _replay(args: argparse.Namespace) -> int:
    import time

    started = time.perf_counter()
    if args.json is not None and (args.json.is_dir() or not args.json.parent.is_dir()):
        raise ConfigError(f"--json {args.json}: name a file in an existing folder")
    if args.play is not None:
        return _replay_play(args, started)
    if args.song is None:
        raise ConfigError("replay --markers needs --song: the song danced in the recording")
    if args.height is None and args.body is None and not args.calibrate_from_start:
        raise ConfigError("replay --markers needs the player: --height, --body or "
                          "--calibrate-from-start")
    return _replay_markers(args, started)


def _replay_markers(args: argparse.Namespace, started: float) -> int:
    from clonemotion.body import calibrate, calibration_of_body
    from clonemotion.body.bodyfile import read_body_file
    from clonemotion.errors import MarkerFileError
    from clonemotion.evaluate import EvaluationSettings
    from clonemotion.game import PlaySetup, Session, prepare_play
    from clonemotion.game.playlog import frames_of
    from clonemotion.kinematics import Body
    from clonemotion.songs import load_song
    from clonemotion.tracking.c3d import read_marker_c3d

    folder = Path(args.song) if Path(args.song).is_dir() else _song_folder(args, args.song)
    song = load_song(folder, check_media=False)
    marker_map = args.marker_map
    if marker_map is not None and Path(marker_map).is_file():
        marker_map = Path(marker_map).read_text(encoding="utf-8").strip()
    recording = read_marker_c3d(args.markers, marker_map, args.up)
    if recording.rate_hz < MIN_REPLAY_HZ:
        raise MarkerFileError(args.markers, f"{recording.rate_hz:g} frames a second is too few "
                              f"to judge a dance", hint=f"record at {MIN_REPLAY_HZ} Hz or more")
    if args.calibrate_from_start:
        calibration = calibrate(recording.t_s, recording.positions_m, recording.visible,
                                placement=args.placement, start_s=float(recording.t_s[0]),
                                standing=True)
    elif args.body is not None:
        calibration = read_body_file(args.body)
    else:
        calibration = calibration_of_body(Body.from_stature(args.height))
    setup = PlaySetup(song.id, calibration, EvaluationSettings.from_config(args.settings))
    motion, chart = prepare_play(song, calibration)
    t_s = args.start_s + recording.t_s
    song_start, song_end = chart.reference.t_s[0], chart.reference.t_s[-1]
    dance_s = song_end - song_start
    if min(t_s[-1], song_end) - max(t_s[0], song_start) < 0.5 * dance_s:
        short = t_s[-1] - t_s[0] < 0.5 * dance_s  # no --start-s can make it cover the dance
        raise MarkerFileError(
            args.markers, f"it covers {t_s[0]:.1f}-{t_s[-1]:.1f} s of music time but {song.id} "
            f"dances {song_start:.1f}-{song_end:.1f} s",
            hint=f"record the whole song: the recording lasts {t_s[-1] - t_s[0]:.1f} s, the "
            f"dance {dance_s:.1f} s" if short else "say with --start-s when in the song the "
            "recording starts")
    session = _replay_through(args, song, calibration, motion,
                              Session(chart, settings=setup.settings),
                              frames_of(t_s, recording.positions_m, recording.visible))
    _show_result(args, song, session, recording.frame_count,
                 float(recording.t_s[-1] - recording.t_s[0]), started)
    return 0


def _replay_play(args: argparse.Namespace, started: float) -> int:
    from clonemotion.errors import SongError
    from clonemotion.game import Session, prepare_play
    from clonemotion.game.playlog import read_play, song_fingerprint
    from clonemotion.songs import load_song

    play = read_play(args.play)
    song = load_song(_song_folder(args, play.setup.song_id), check_media=False)
    if song_fingerprint(song) != play.song_fingerprint:
        raise SongError(song.folder, f"the song has changed since the play {play.folder} was "
                        "recorded, so its result cannot be reproduced",
                        hint="replay it with the song as it was")
    motion, chart = prepare_play(song, play.setup.calibration)
    session = Session(chart,
                      settings=play.setup.settings, start_s=play.setup.start_s,
                      end_s=play.setup.end_s)
    _replay_through(args, song, play.setup.calibration, motion, session, play.frames)
    times = [frame.t_s for frame in play.frames]
    result = _show_result(args, song, session, len(times), times[-1] - times[0], started)
    summary = result.summary()
    found = {key: summary[key] for key in ("score", "moment_score", "grade")}
    found["advice"] = [item["text"] for item in summary["advice"]]
    if found != play.shown:
        shown = play.shown
        advice = "; ".join(shown.get("advice", ())) or "none"
        print(f"the replay DIFFERS from the play, which showed score {shown.get('score')} "
              f"({shown.get('grade')}), moment by moment {shown.get('moment_score')}, advice: "
              f"{advice}", file=sys.stderr)
        return 1
    print("the same result as the play showed")
    return 0


def _replay_through(args: argparse.Namespace, song, calibration, motion, session, frames):
    """Feed the recording to the session: as fast as the CPU allows, or filming every picture
    the cabinet shows (--frames, --video)."""
    from clonemotion.game.playlog import replay_frames

    if args.frames is None and args.video is None:
        return replay_frames(session, frames)
    import math

    from clonemotion.game.cabinet import song_length_s
    from clonemotion.game.states import Dance
    from clonemotion.render.display import offscreen
    from clonemotion.render.film import film_play
    from clonemotion.render.offscreen import PngFrames, VideoFile
    from clonemotion.render.view import FrameViewer
    from clonemotion.songs import load_song

    if not 1 <= args.fps <= 240:
        raise ConfigError(f"--fps {args.fps:g}: give 1 to 240 pictures a second")
    width, height = _film_size(args)
    if song.music_duration_s is None:  # read without its media: the film shows how long it is
        song = load_song(song.folder)
    start_s = session.start_s if math.isfinite(session.start_s) else 0.0
    end_s = session.end_s if math.isfinite(session.end_s) else song_length_s(song)
    dance = Dance(song, motion, session, start_s, 1.0, calibration, start_s, end_s)
    writer = PngFrames(args.frames) if args.frames is not None else \
        VideoFile(args.video, args.fps, (width, height))
    renderer = offscreen(width, height)
    try:
        with writer:
            filmed = film_play(dance, list(frames), renderer.render, writer.write,
                               fps=args.fps, viewer=FrameViewer(args.settings["display.facing"]))
    finally:
        renderer.close()
    where = args.frames if args.frames is not None else args.video
    print(f"filmed {filmed.play_pictures + filmed.results_pictures} pictures of {width}x{height} "
          f"at {args.fps:g} a second into {where}")
    return session


def _film_size(args: argparse.Namespace) -> tuple[int, int]:
    if args.size is None:
        return args.settings["display.width"], args.settings["display.height"]
    try:
        width, height = (int(part) for part in args.size.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size {args.size!r}: give WIDTHxHEIGHT, such as 1280x720") from None
    if not (64 <= width <= 7680 and 64 <= height <= 4320):
        raise ConfigError(f"--size {args.size}: from 64x64 to 7680x4320")
    return width, height


def _show_result(args: argparse.Namespace, song, session, frames: int, duration_s: float,
                 started: float):
    import json
    import time

    from clonemotion.atomicfile import write_atomic

    result = session.finish()
    print(f"{song.title}: score {result.score:.0f} ({result.grade}), moment by moment "
          f"{result.moment_score:.0f}")
    for limb in result.limbs:
        print(f"  {limb.marker.replace('_', ' ')}: {limb.score:.0f} (timing {limb.timing:.0f}, "
              f"posture {limb.posture:.0f}, {limb.mean_shift_s * 1000:.0f} ms off on average)")
    for item in result.advice:
        print(f"  advice: {item.text}")
    if not result.advice:
        print("  advice: none — well danced")
    if session.late_frames:
        print(f"  {session.late_frames} frames came out of time order and were left out")
    if args.json is not None:
        document = {"song": song.id, **result.summary(), "frames": frames,
                    "duration_s": round(duration_s, 3),
                    "elapsed_s": round(time.perf_counter() - started, 3)}
        write_atomic(args.json, json.dumps(document, indent=1) + "\n")
    return result


def _play(args: argparse.Namespace) -> int:
    from datetime import datetime

    from clonemotion.game.headless import load_script, run_headless
    from clonemotion.game.host import open_cabinet

    if not args.headless:
        return _play_window(args)
    if args.script is None:
        raise ConfigError("play --headless needs --script FILE: the buttons to press and the "
                          "dancers (examples/evening.toml is one)")
    script = load_script(args.script)
    try:
        epoch = datetime.fromisoformat(args.epoch or "2026-01-02T18:00:00+00:00")
    except ValueError:
        raise ConfigError(f"--epoch {args.epoch!r} is not an ISO 8601 time such as "
                          "2026-01-02T18:00:00+00:00") from None
    if epoch.tzinfo is None:
        epoch = epoch.astimezone()
    settings = with_overrides(args.settings, script.settings, f"{args.script} [settings]")
    machine = open_cabinet(settings, epoch, seed=script.seed)
    _print_problems(machine)
    if script.shots:
        print(f"clonemotion: the script's {len(script.shots)} [[screenshot]] entries are not "
              "taken: the headless cabinet draws nothing (run `clonemotion play --script` "
              "without --headless for the window)", file=sys.stderr)
    purse = machine.cabinet.credits
    try:
        run = run_headless(machine, script)
        store = purse.store
        played = store.plays_per_song()
        print(f"in the database {store.path}: coins {store.coins_total()}, plays "
              f"{sum(p.plays for p in played)}; credits now: "
              f"{purse.display() or 'none shown (home mode)'}")
        for song in played:
            best = store.high_scores(song.song)[:1]
            if best:
                print(f"  best {song.song}: {best[0].name} {best[0].score:.0f}")
    finally:
        purse.credits.close()
    return 1 if run.undone else 0


def _print_problems(machine) -> None:
    """What the cabinet found wrong as it opened (songs left off the wheel), for the operator's
    terminal or log as well as the screen."""
    for problem in machine.cabinet.messages:
        print(f"clonemotion: {problem}", file=sys.stderr)
    if not machine.cabinet.songs:
        why = ("clonemotion songs check says what is wrong" if machine.cabinet.messages else
               "the song list offers none: clonemotion songs enable ID, or the operator "
               "menu's Songs page")
        print(f"clonemotion: no song can be played: the cabinet takes no game until one can "
              f"({why})", file=sys.stderr)


def _play_window(args: argparse.Namespace) -> int:
    """The cabinet in its window, in real time. With --script, the script's presses, dancers
    (no tracker) and screenshots; with tracker.source = "synthetic", a dancer plays each game
    (the demo without a tracker)."""
    import time
    from contextlib import ExitStack
    from datetime import datetime

    from clonemotion.audio import AudioDirector, open_mixer
    from clonemotion.body.calibrate import calibration_pose
    from clonemotion.game.headless import Dancer, Script, ScriptedCabinet, load_script
    from clonemotion.game.host import open_cabinet
    from clonemotion.game.input import InputMapper, open_joysticks
    from clonemotion.game.operator import Operator
    from clonemotion.kinematics import Body
    from clonemotion.render.display import window_renderer
    from clonemotion.render.view import FrameViewer
    from clonemotion.render.window import Window
    from clonemotion.tracking.doctor import diagnose
    from clonemotion.tracking.registry import open_source
    from clonemotion.window_host import TrackerLink, WindowHost

    script = load_script(args.script) if args.script is not None else None
    settings = args.settings if script is None else \
        with_overrides(args.settings, script.settings, f"{args.script} [settings]")
    started = time.perf_counter()
    tracker = scripted = None
    if script is not None:
        scripted = ScriptedCabinet(script)
    elif settings["tracker.source"] == "synthetic":
        scripted = ScriptedCabinet(Script((), (Dancer(),)), report=lambda line: None)
    else:
        _, seed_pose = calibration_pose(Body.from_stature(1.70))
        tracker = TrackerLink(lambda config: open_source(
            config, clock=lambda: time.perf_counter() - started, seed_pose_m=seed_pose))
    with ExitStack() as stack:
        window = Window.from_config(settings)
        stack.callback(window.close)
        for note in window.notes:  # the operator's, not the players': not on the screens
            print(f"clonemotion: display: {note}", file=sys.stderr)
        renderer = window_renderer(window)
        stack.callback(renderer.release)
        mixer = open_mixer(settings)
        stack.callback(mixer.close)

        def devices(config) -> list[str]:
            """The operator's Devices page: the doctor's report on the running game."""
            renderer_name = window.ctx.info.get("GL_RENDERER", "?")
            return (diagnose(config) + audio.doctor_lines()
                    + [f"display: {window.width}x{window.height} window, OpenGL "
                       f"{window.ctx.version_code / 100:.1f} on {renderer_name}"]
                    + [f"display: {note}" for note in window.notes])

        machine = open_cabinet(settings, datetime.now().astimezone(),
                               seed=script.seed if script is not None else
                               time.time_ns() % 2**31,
                               operator=lambda: Operator(diagnose=devices))
        _print_problems(machine)
        stack.callback(machine.cabinet.credits.credits.close)
        audio = AudioDirector(mixer, machine.cabinet.songs_folder, lambda: machine.cabinet.config)
        stack.callback(audio.close)
        if tracker is not None:
            stack.callback(tracker.shutdown)
        open_joysticks()
        host = WindowHost(machine, window, renderer, FrameViewer(settings["display.facing"]),
                          audio, InputMapper.from_config(settings), tracker=tracker,
                          scripted=scripted, clock=time.perf_counter, started_s=started)
        host.run(script.end_s if script is not None else None,
                 stop_when_done=script is not None)
    if host.frames.seconds:
        print(f"frames: median {host.frames.median_ms():.1f} ms over the last "
              f"{len(host.frames.seconds)}")
    if host.latency.seconds:
        print(f"tracker sample to the picture showing it: median {host.latency.median_ms():.1f}"
              " ms")
    return 1 if script is not None and scripted.finish(machine).undone else 0


def _plays_list(args: argparse.Namespace) -> int:
    from clonemotion.game.playlog import list_plays

    folder = args.settings.path("plays.folder")
    plays = list_plays(folder)
    if not plays:
        print(f"no recorded plays in {folder}")
    for path, about in plays:
        shown = about.get("result", {})
        print(f"{path.name}  {about.get('song', '?')}  score {shown.get('score', '?')} "
              f"({shown.get('grade', '?')})")
    return 0


def _plays_clear(args: argparse.Namespace) -> int:
    from clonemotion.game.playlog import clear_plays, list_plays

    folder = args.settings.path("plays.folder")
    if not args.yes:
        print(f"{len(list_plays(folder))} recorded plays in {folder}; run `clonemotion plays "
              "clear --yes` to delete them")
        return 1
    print(f"deleted {clear_plays(folder)} recorded plays from {folder}")
    return 0


def _record(args: argparse.Namespace) -> int:
    from clonemotion.tracking.c3d import write_marker_c3d
    from clonemotion.tracking.registry import collect, on_grid, open_source, sample_rate_hz

    if args.seconds is not None and not args.seconds > 0:
        raise ConfigError(f"--seconds {args.seconds:g}: give a positive number of seconds")
    if args.out.is_dir() or not args.out.parent.is_dir():
        raise ConfigError(f"--out {args.out}: name a file in an existing folder")
    motion = None
    if args.height is not None and args.song is None:
        raise ConfigError("--height is the height of the synthetic dancer of --song: give "
                          "--song too")
    if args.song is not None:
        from clonemotion.body import calibration_of_body
        from clonemotion.game.session import prepare_play
        from clonemotion.kinematics import Body
        from clonemotion.kinematics.body import skeleton_stature_m
        from clonemotion.songs import load_song
        from clonemotion.songs.derived import reference_motion

        folder = Path(args.song) if Path(args.song).is_dir() else _song_folder(args, args.song)
        song = load_song(folder, check_media=False)
        if args.height is None:
            motion = reference_motion(song)
        else:
            motion, _ = prepare_play(song, calibration_of_body(Body.from_stature(args.height)))
        print(f"the synthetic dancer is {skeleton_stature_m(motion.skeleton):.2f} m tall "
              "(replay --height takes the same)", file=sys.stderr)
    source = open_source(args.settings, args.source, motion=motion)
    print(f"recording from {source.name}"
          + (f" for {args.seconds:g} s" if args.seconds else "; Ctrl-C stops") + " ...",
          file=sys.stderr, flush=True)
    try:
        frames = collect(source, args.seconds,
                         on_status=lambda event: _progress(f"{event.status.value}: "
                                                           f"{event.detail}"))
    finally:
        source.close()
    if not frames:
        raise ConfigError(f"{source.name} delivered no marker frames; nothing written (check "
                          "`clonemotion doctor`)")
    rate_hz = sample_rate_hz(frames) if len(frames) > 1 else float(
        args.settings["tracker.rate_hz"] or 60)
    grid = on_grid(frames, rate_hz)
    write_marker_c3d(args.out, grid, rate_hz)
    seen = sum(int(f.visible.sum()) for f in grid) / (5 * len(grid))
    print(f"wrote {args.out}: {len(grid)} frames at {rate_hz:g} Hz ({len(grid) - len(frames)} "
          f"lost on the way), markers seen in {seen:.0%} of the samples")
    lasted_s = grid[-1].t_s - grid[0].t_s
    if args.seconds is not None and lasted_s + 2.0 / rate_hz < args.seconds:
        print(f"the source stopped after {lasted_s:.1f} s, before the {args.seconds:g} s asked "
              "(its dance or recording ended)", file=sys.stderr)
    return 0


def _doctor(args: argparse.Namespace) -> int:
    from clonemotion.audio import doctor_lines as sound_lines
    from clonemotion.render.gl import doctor_lines as display_lines
    from clonemotion.tracking.doctor import diagnose

    for line in diagnose(args.settings) + sound_lines(args.settings) + display_lines():
        print(line)
    return 1 if args.settings_problems else 0


def _bench(args: argparse.Namespace) -> int:
    try:
        from benchmarks.__main__ import main as bench_main
    except ImportError:
        raise ConfigError("the benchmarks are not installed: run `clonemotion bench` from a "
                          "checkout of the repository, or `python -m benchmarks` there") from None
    argv = []
    if args.json:
        argv += ["--json", str(args.json)]
    if args.corpus:
        argv += ["--corpus", str(args.corpus)]
    return bench_main(argv)


def main(argv: Sequence[str] | None = None) -> int:
    tune_allocator()
    # Text for people may hold characters a terminal's encoding lacks: show "?" rather than fail.
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="replace")
    warnings.simplefilter("ignore", SongWarning)  # the song commands print warnings themselves
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # pygame's greeting is not ours
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")  # its warnings are ours to say, in words
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.error("give a COMMAND: clonemotion --help lists them")
    try:
        args.settings_problems = []
        if args.command == "doctor":  # a wrong setting is one of the things it is there to tell
            args.settings, args.settings_problems = usable_config(args.config)
            for problem in args.settings_problems:
                print(f"settings: {problem}")
            if args.settings_problems:
                print("  the checks below take the default for each setting that is wrong")
        elif args.command != "config" or args.config_command != "check":
            args.settings = load_config(args.config)
        return args.handler(args)
    except CloneMotionError as error:
        print(f"clonemotion: error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # what it wrote is whole: every file the game keeps is atomic
        print("clonemotion: stopped (Ctrl-C)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like, which stopped reading
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as error:
        if error.errno != errno.ENOSPC:
            raise
        print(f"clonemotion: error: no space left to write the output ({error.strerror})",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
