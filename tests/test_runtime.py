"""Process tuning applied by the entry points (clonemotion.runtime)."""

import sys

from clonemotion.runtime import tune_allocator


def test_allocator_tuning_applies_on_linux_and_is_harmless_elsewhere():
    applied = tune_allocator()
    assert isinstance(applied, bool)
    if sys.platform.startswith("linux"):
        assert applied
