"""MJCF scenes of mujoco-datagen, shipped as package data.

``assets.path("peg_stage/peg_stage.xml")`` finds a file whether the package is
installed editable or from a wheel.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["path"]


def path(name: str) -> Path:
    """Absolute path of an asset file, e.g. ``path("peg_stage/peg_stage.xml")``."""
    candidate = Path(str(resources.files(__name__).joinpath(name)))
    if not candidate.is_file():
        raise FileNotFoundError(f"no asset named {name!r} (looked at {candidate})")
    return candidate
