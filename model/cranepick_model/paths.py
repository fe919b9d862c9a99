"""Paths as an artefact may record them: never the absolute paths of the machine that made it.

A model's manifest and card travel (into the repository, onto the crane PC), so the folders they
name are written relative to the repository when inside it (``build/datasets/train``) and by their
last two parts otherwise (``.../datasets/heldout``): enough to tell which run and dataset it was,
nothing of the machine's layout.
"""

from __future__ import annotations

import os
import re

REPOSITORY = os.path.realpath(os.path.join(os.path.dirname(__file__), "..", ".."))
_ABSOLUTE = re.compile(r"(?<![\w.~-])/[^\s'\"`,;()\[\]]+")


def portable(path: str) -> str:
    """`path` relative to the repository when it lies inside it, else ``.../PARENT/NAME``."""
    if not os.path.isabs(path):
        return path
    real = os.path.realpath(path)
    if real == REPOSITORY or real.startswith(REPOSITORY + os.sep):
        return os.path.relpath(real, REPOSITORY)
    parts = [p for p in real.split(os.sep) if p]
    return ".../" + "/".join(parts[-2:])


def portable_text(text: str) -> str:
    """`text` with every absolute path in it made portable (a command line, a note)."""
    return _ABSOLUTE.sub(lambda m: portable(m.group(0)), text)


def portable_tree(value):
    """A copy of a JSON-like value (dicts, lists, strings) with portable_text on every string."""
    if isinstance(value, str):
        return portable_text(value)
    if isinstance(value, dict):
        return {k: portable_tree(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(portable_tree(v) for v in value)
    return value
