"""The README's pictures of the game, made offscreen from fixed moments of a scripted game (the
headless cabinet of tests/render_scenes.py), so anyone can make them again:

    .venv/bin/python scripts/screenshots.py            # writes assets/screenshots/*.png

play.png: a song 11.6 s in (the character, the player's avatar over it, ghosts sliding in,
flashes); results.png: the results screen that follows.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from clonemotion.render.display import offscreen  # noqa: E402
from clonemotion.render.offscreen import write_png  # noqa: E402
from clonemotion.render.view import FrameViewer  # noqa: E402
from tests.render_scenes import scene_machine  # noqa: E402

SIZE = (1280, 720)
MOMENTS = (("play", "play", 11.6), ("results", "results", 1.0))


def main() -> int:
    target = ROOT / "assets" / "screenshots"
    target.mkdir(parents=True, exist_ok=True)
    renderer = offscreen(*SIZE)
    try:
        for name, screen, after_s in MOMENTS:
            with tempfile.TemporaryDirectory() as folder:
                machine, now = scene_machine(Path(folder), screen, after_s)
                picture = renderer.render(FrameViewer().view(machine, now))
                machine.cabinet.credits.credits.close()
            write_png(target / f"{name}.png", picture)
            print(f"wrote {target / f'{name}.png'}")
    finally:
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
