"""Where the installed package keeps its data: the mandated top-level ``models/`` folder ships as the package
``cubli_mj.models`` (see ``pyproject.toml``), so the same code finds it in a checkout (an editable install maps
the package onto the folder) and in a wheel."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def models_dir() -> Path:
    """The folder of the parameter files, ``models/`` in a checkout, ``cubli_mj/models/`` in a wheel."""
    return Path(str(resources.files("cubli_mj.models")))


def model_file(name: str) -> Path:
    """A file of ``models/``, e.g. ``model_file("cubli.toml")`` or ``model_file("generated/cubli.xml")``."""
    return models_dir() / name
