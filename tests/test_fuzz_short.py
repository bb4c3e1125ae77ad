"""The short fuzzing run in the default tests (scripts/fuzz.py holds the long one: 10^6 USB
reports, 10^4 mutants of each file kind): random and truncated USB reports and mutated files of
every kind a person can feed the game raise nothing but the project's own errors, and a file
reader's error names the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.project_scripts import load

ROOT = Path(__file__).resolve().parents[1]


FUZZ = load("fuzz")
TARGETS = ["usb"] + [target.name for target in FUZZ.file_targets()]


@pytest.mark.parametrize("target", TARGETS)
def test_mutated_input_gives_only_the_projects_errors_naming_the_file(target):
    outcomes = FUZZ.run(count=20_000, files=150, seed=11, only={target})
    assert len(outcomes) == 1
    outcome = outcomes[0]
    assert outcome.cases >= 150
    assert 0 < outcome.refused <= outcome.cases  # the mutants do reach the checks
    assert outcome.faults == [], outcome.faults[:5]
