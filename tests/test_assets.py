"""Bundled assets are what their recipes make."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from clonemotion.motion import format_bvh

MOTIONS = Path(__file__).resolve().parents[1] / "assets" / "motions"


def test_wave_bvh_is_what_its_recipe_writes():
    spec = importlib.util.spec_from_file_location("make_wave", MOTIONS / "make_wave.py")
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    assert (MOTIONS / "wave.bvh").read_text() == format_bvh(recipe.wave())
