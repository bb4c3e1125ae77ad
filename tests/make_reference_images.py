"""The 3D scene's fixed scenes, and the reference pictures made of them.

Run ``.venv/bin/python tests/make_reference_images.py`` from the repository root to draw
``tests/images/scene_*.png`` again (after a change to the scene that is meant to change them:
look at them before committing). ``tests/test_render_scene.py`` compares the scene with them
(the tolerance is stated there).

The views come from the headless cabinet (``tests/render_scenes.py``), with no HUD:

- ``arriving``: the play 12 s into the first song, the moment a key posture reaches the
  character (the next ghost on it, offset 0) with the last key's flashes fading;
- ``sliding``: half a second earlier, the four ghosts on their way in from the right;
- ``flash``: 0.4 s earlier, a key's flashes just made (0.03 s old) at the avatar's hands;
- ``calibration``: the calibration screen half a second in, the silhouette and the markers.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from the checkout
    sys.path.insert(0, str(ROOT))

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

from clonemotion.render.offscreen import Offscreen  # noqa: E402
from clonemotion.render.view import FrameView, FrameViewer  # noqa: E402
from tests.render_scenes import scene_machine  # noqa: E402

IMAGES = ROOT / "tests" / "images"
REFERENCE_SIZE = (320, 180)
# Seconds before the machine's stop (12 s into the play) each play scene is seen at.
PLAY_SCENES = {"arriving": 0.0, "sliding": 0.5, "flash": 0.4}


def play_machine(tmp: Path):
    """The cabinet 12 s into the first song's play, and the time there."""
    return scene_machine(tmp, "play", 12.0)


def calibration_view(tmp: Path, facing: str = "mirror") -> FrameView:
    machine, now = scene_machine(tmp, "calibration", 0.5)
    return FrameViewer(facing).view(machine, now)


def play_views(machine, now_s: float, facing: str = "mirror") -> dict[str, FrameView]:
    viewer = FrameViewer(facing)
    return {name: viewer.view(machine, now_s - before_s)
            for name, before_s in PLAY_SCENES.items()}


def reference_views(tmp: Path) -> dict[str, FrameView]:
    """Every reference scene by name."""
    machine, now = play_machine(tmp / "play")
    views = play_views(machine, now)
    views["calibration"] = calibration_view(tmp / "calibration")
    return views


def reference_path(name: str) -> Path:
    return IMAGES / f"scene_{name}.png"


def main() -> int:
    IMAGES.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        (root / "play").mkdir()
        (root / "calibration").mkdir()
        views = reference_views(root)
    with Offscreen(*REFERENCE_SIZE) as offscreen:
        for name, view in views.items():
            picture = offscreen.render(view)
            cv2.imwrite(str(reference_path(name)), picture[..., ::-1])
            print(f"wrote {reference_path(name).relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
