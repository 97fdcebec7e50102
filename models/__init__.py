"""Boom definition files (TOML) and the MuJoCo models generated from them (MJCF).

Importable as ``boompump.models`` so that the default boom ships with the package.
"""

from importlib import resources
from pathlib import Path


def path(name: str) -> Path:
    """Path of a file shipped in models/, e.g. ``path("boom40.toml")``."""
    return Path(str(resources.files(__name__).joinpath(name)))
