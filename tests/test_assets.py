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


def test_the_installed_assets_are_found_when_there_is_no_checkout(tmp_path, monkeypatch):
    """After `pip install .` the shaders and fonts are in <prefix>/share/clonemotion/assets
    (pyproject's data-files): the display finds them there."""
    import tomllib

    from clonemotion import assets

    installed = tmp_path / "share" / "clonemotion" / "assets"
    (installed / "shaders").mkdir(parents=True)
    monkeypatch.setattr(assets, "CHECKOUT", tmp_path / "no-checkout")
    monkeypatch.setattr(assets, "INSTALLED", installed)
    assert assets.assets_folder() == installed
    monkeypatch.setattr(assets, "CHECKOUT", MOTIONS.parent)
    assert assets.assets_folder() == MOTIONS.parent  # a checkout wins
    # and pyproject installs every folder the display reads
    project = tomllib.loads((MOTIONS.parents[1] / "pyproject.toml").read_text())
    installed_folders = project["tool"]["setuptools"]["data-files"]
    assert set(installed_folders) == {"share/clonemotion/assets/shaders",
                                      "share/clonemotion/assets/fonts"}
