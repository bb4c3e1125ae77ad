"""Make the golden plays in ``tests/golden/``: small recordings of the synthetic dancer playing
parts of the bundled songs through the Session, each with the result it must replay to.

Run ``python -m tests.make_golden`` from the repository root only when a change is meant to
alter results; commit the new files with the reason in the message. ``tests/test_golden.py``
replays them and demands exactly these results.
"""

from __future__ import annotations

import json
import shutil
from datetime import datetime
from pathlib import Path

import numpy as np

from clonemotion.body import calibration_of_body
from clonemotion.evaluate import EvaluationSettings, Result
from clonemotion.game import PlaySetup, Session, prepare_chart
from clonemotion.game.playlog import write_play
from clonemotion.kinematics import Body
from clonemotion.retarget import retarget
from clonemotion.songs import load_song
from clonemotion.songs.derived import reference_motion, song_contacts
from clonemotion.tracking.frame import MarkerFrame
from clonemotion.tracking.synthetic import perform

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
RATE_HZ = 60.0
WHEN = datetime(2026, 12, 16, 12, 0, 0)
# (name, song, stature, practice range, what the dancer does)
PLAYS = (
    ("first-steps-close", "first-steps", 1.62, (15.0, 30.0),
     dict(delay_s=0.06, noise_m=0.004)),
    ("neon-shuffle-late", "neon-shuffle", 1.80, (20.0, 35.0),
     dict(delay_s=0.3, noise_m=0.005, dropout=0.05)),
    ("thunder-stomp-timid-arm", "thunder-stomp", 1.45, (10.0, 25.0),
     dict(delay_s=0.1, noise_m=0.005, amplitude={"right_hand": 0.5}, dropout=0.1,
          dropout_run_frames=6)),
)


def expected(result: Result, song_id: str, frames: int) -> dict:
    """What a golden play must replay to: every flash and piece of advice, and the scores to a
    thousandth of a point. (Not to the last bit: another processor's vector units may round
    the last bit of a sine differently; a replay on the machine that played is checked bit for
    bit by ``tests/test_game_playlog.py``.)"""
    return {"song": song_id, **result.summary(), "frames": frames}


def make(name: str, song_id: str, stature_m: float, section: tuple[float, float],
         dance: dict) -> Path:
    song = load_song(ROOT / "songs" / song_id, check_media=False)
    setup = PlaySetup(song.id, calibration_of_body(Body.from_stature(stature_m)),
                      EvaluationSettings(), start_s=section[0], end_s=section[1])
    chart = prepare_chart(song, setup.calibration)
    session = Session(chart, settings=setup.settings, start_s=setup.start_s, end_s=setup.end_s)
    # The dancer plays the section and a little either side, as a player would.
    t_s = np.arange(section[0] - 1.0, section[1] + 1.0, 1.0 / RATE_HZ)
    reference = reference_motion(song)
    on_body = retarget(reference, setup.calibration.body, song_contacts(song, reference)).motion
    markers, visible = perform(on_body, t_s - song.offset_s, seed=len(name), **dance)
    for t, m, v in zip(t_s, markers, visible):
        session.feed(MarkerFrame(float(t), m, v))
    result = session.finish()
    target = GOLDEN / name
    shutil.rmtree(target, ignore_errors=True)
    written = write_play(GOLDEN, song, setup, session, WHEN)
    written.rename(target)
    (target / "expected.json").write_text(
        json.dumps(expected(result, song.id, session.frames), indent=1) + "\n")
    return target


def main() -> None:
    GOLDEN.mkdir(exist_ok=True)
    for play in PLAYS:
        folder = make(*play)
        document = json.loads((folder / "expected.json").read_text())
        print(f"{folder.relative_to(ROOT)}: score {document['score']}, grade "
              f"{document['grade']}, {document['frames']} frames")


if __name__ == "__main__":
    main()
