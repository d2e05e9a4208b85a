"""Old import paths kept for one release (0.2.x): each warns once and hands over the
module at its new path, so every name (private ones included) stays reachable."""

from __future__ import annotations

import importlib
import sys
import warnings

REMOVED_IN = "0.3.0"


def moved(old: str, new: str) -> None:
    """Make the module `old` (being imported) an alias of `new`, with a warning."""
    warnings.warn(
        f"{old} moved to {new}; the old path is removed in swarm_marl {REMOVED_IN}",
        DeprecationWarning,
        stacklevel=3,
    )
    sys.modules[old] = importlib.import_module(new)
