"""Fixed moments of a game for the display tests: the headless cabinet run on its simulated
clock to a chosen moment, so every scene is the same on every machine.

``scene_machine(tmp, "play", after_s=...)`` gives the cabinet's machine and the time, stopped on
a screen once it has been up ``after_s`` seconds (the first song on the wheel, a player of 1.70 m
following 0.1 s late). ``until`` stops instead where a predicate of (machine, now) holds.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from clonemotion.config import load_config
from clonemotion.game.headless import load_script, run_headless
from clonemotion.game.host import open_cabinet

ROOT = Path(__file__).resolve().parents[1]
EPOCH = datetime(2026, 12, 1, 20, 0, tzinfo=UTC)

SCRIPT = """
seed = 3
end_s = 400
[[players]]
stature_m = 1.70
delay_s = 0.1
noise_m = 0.003
[[press]]
t_s = 1.0
action = "start"
[[press]]
on = "select"
after_s = 1.0
action = "select"
[[press]]
on = "results"
after_s = 20.0
action = "start"
"""


def venue(tmp: Path) -> Path:
    """A cabinet's folder with the bundled songs, free play, plays not recorded."""
    if not (tmp / "songs").exists():
        shutil.copytree(ROOT / "songs", tmp / "songs", ignore=shutil.ignore_patterns(".cache"))
    config = tmp / "config.toml"
    config.write_text('[songs]\nfolder = "songs"\n[plays]\nfolder = "plays"\nrecord = false\n'
                      '[cabinet]\ncoin_mode = "free"\ndatabase = "cabinet.sqlite"\n')
    (tmp / "script.toml").write_text(SCRIPT)
    return config


def scene_machine(tmp: Path, screen: str | None = None, after_s: float = 0.0, *,
                  until: Callable | None = None):
    """The machine stopped on ``screen`` ``after_s`` into it (or where ``until`` holds), and
    the simulated time there."""
    config = load_config(venue(tmp))
    script = load_script(tmp / "script.toml")
    machine = open_cabinet(config, EPOCH, seed=script.seed)
    stop: dict = {}

    def at(machine, now_s: float) -> bool:
        if until is not None:
            done = until(machine, now_s)
        else:
            came_up = machine.transitions[-1].t_s if machine.transitions else 0.0
            done = machine.state.name == screen and now_s - came_up >= after_s
        if done:
            stop["now_s"] = now_s
        return done

    run_headless(machine, script, report=lambda line: None, on_tick=at)
    if "now_s" not in stop:
        raise AssertionError(f"the scripted game never reached {screen or until}")
    return machine, stop["now_s"]


def song_and_screenshot_script(*, seed: int, end_s: float, shot_after_s: float) -> str:
    """A script for the hosts that draw: start (free play), the first song, a screenshot
    ``shot_after_s`` into its play (``play.png`` beside the script)."""
    return f"""
seed = {seed}
end_s = {end_s}
[[press]]
t_s = 0.5
action = "start"
[[press]]
on = "select"
after_s = 0.5
action = "select"
[[screenshot]]
on = "play"
after_s = {shot_after_s}
file = "play.png"
"""
