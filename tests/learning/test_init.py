"""lvibra.learning's curated API: every name in __all__ resolves."""

from __future__ import annotations

import lvibra.learning


def test_every_name_in_all_resolves():
    names = lvibra.learning.__all__
    assert len(set(names)) == len(names) and len(names) <= 30
    for name in names:
        assert getattr(lvibra.learning, name) is not None, name
