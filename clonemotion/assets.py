"""The game's bundled files (``assets/``: shaders, fonts, motions): the checkout's, or where
``pip install`` puts them (``<prefix>/share/clonemotion/assets``, pyproject's data-files)."""

from __future__ import annotations

import sys
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[1] / "assets"
INSTALLED = Path(sys.prefix) / "share" / "clonemotion" / "assets"


def assets_folder() -> Path:
    """The checkout's ``assets`` when there is one, else the installed copy; the checkout's
    when neither is there (the error of whoever needs a file then names the file missing)."""
    return INSTALLED if not CHECKOUT.is_dir() and INSTALLED.is_dir() else CHECKOUT
