"""The game in a real window, on a virtual X server (Xvfb, which .ci/run installs): `clonemotion
play --script` runs a game from the coin to the song, takes a screenshot during the song, and the
picture shows the character and the sliding ghosts where the view put them — not a black frame.
The screenshot's facts (the .json beside it) say where the figures were; the camera
(render.scene.project) says where on the picture that is."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from clonemotion.kinematics.game import GAME_JOINTS
from clonemotion.render.renderer import BACKGROUND
from clonemotion.render.scene import project
from tests.render_scenes import song_and_screenshot_script, venue

WIDTH, HEIGHT = 640, 360
SCRIPT = song_and_screenshot_script(seed=2, end_s=12.5, shot_after_s=6.5)


@pytest.fixture(scope="module")
def display():
    """A virtual X server for this module's tests; its DISPLAY."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb; .ci/run does)")
    read, write = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(write), "-screen", "0", "1280x720x24",
                               "-nolisten", "tcp"], pass_fds=(write,),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as answer:
        number = answer.readline().strip()
    if not number:
        server.kill()
        pytest.fail("Xvfb started but did not say which display it serves")
    yield f":{number}"
    server.terminate()
    server.wait(timeout=10)


def test_a_scripted_game_in_a_window_shows_the_character_and_the_ghosts(tmp_path, display):
    config = venue(tmp_path)
    with config.open("a") as settings:
        settings.write(f"[display]\nwidth = {WIDTH}\nheight = {HEIGHT}\nvsync = false\n")
    (tmp_path / "window.toml").write_text(SCRIPT)
    environment = {**os.environ, "DISPLAY": display, "SDL_AUDIODRIVER": "dummy"}
    environment.pop("SDL_VIDEODRIVER", None)  # the tests' dummy driver: this one is real
    done = subprocess.run([sys.executable, "-m", "clonemotion", "--config", str(config), "play",
                           "--script", str(tmp_path / "window.toml")], env=environment,
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "select --chosen--> play" in done.stdout
    picture = cv2.cvtColor(cv2.imread(str(tmp_path / "play.png")), cv2.COLOR_BGR2RGB)
    facts = json.loads((tmp_path / "play.json").read_text())
    assert picture.shape == (HEIGHT, WIDTH, 3) and facts["state"] == "play"
    assert picture.std() > 20, "a blank frame"

    background = np.array(BACKGROUND) * 255
    drawn = np.abs(picture.astype(float) - background).sum(axis=2) > 60  # not the background

    def covered(points_m) -> float:
        """The share of these points' pixels (and their 3x3 neighbourhoods) drawn over."""
        pixels = np.round(project(np.array(points_m), WIDTH, HEIGHT)).astype(int)
        inside = (pixels[:, 0] >= 1) & (pixels[:, 0] < WIDTH - 1) & (pixels[:, 1] >= 1) \
            & (pixels[:, 1] < HEIGHT - 1)
        near = [drawn[y - 1:y + 2, x - 1:x + 2].any() for x, y in pixels[inside]]
        return float(np.mean(near)) if near else float("nan")

    trunk = [GAME_JOINTS.index(name) for name in ("pelvis", "chest", "neck", "head")]
    character = np.array(facts["character_m"])
    assert covered(character[trunk]) == 1.0, "the character's trunk is not where it stands"
    middle = project(character[trunk], WIDTH, HEIGHT)[:, 0]
    assert abs(middle.mean() - WIDTH / 2) < WIDTH * 0.1, "the character is not in the middle"
    on_screen = [ghost for ghost in facts["ghosts"]
                 if 0.3 < ghost["offset_m"] < 2.6 and ghost["alpha"] > 0.2]
    assert on_screen, f"no ghost on its way at the screenshot: {facts['ghosts']}"
    for ghost in on_screen:
        joints = np.array(ghost["joints_m"])
        assert covered(joints[trunk]) >= 0.75, f"the ghost of {ghost['t_s']} s is not drawn"
        # it is right of the character by its offset
        shift = project(joints[trunk], WIDTH, HEIGHT)[:, 0].mean() - middle.mean()
        assert shift > 0


def test_with_no_screen_play_says_so_instead_of_drawing_where_nobody_sees(tmp_path):
    config = venue(tmp_path)
    environment = {key: value for key, value in os.environ.items()
                   if key not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    environment["SDL_AUDIODRIVER"] = "dummy"
    done = subprocess.run([sys.executable, "-m", "clonemotion", "--config", str(config),
                           "play"], env=environment, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert "no screen to open the game's window on" in done.stderr
    assert "Traceback" not in done.stderr
