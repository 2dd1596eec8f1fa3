"""The distribution's package list (pyproject.toml) names every package of the tree, mapped as installed: the
mandated top-level controllers/ and models/ folders install inside cubli_mj, so nothing claims a generic
top-level name and a new robot's folders cannot be left out of the wheel unnoticed."""

from __future__ import annotations

import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_in_the_distribution():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = {"cubli_mj": "cubli_mj", **setuptools["package-dir"]}  # package -> folder
    expected = set()
    for package, folder in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            parts = init.parent.relative_to(ROOT / folder).parts
            expected.add(".".join((package, *parts)))
    assert set(setuptools["packages"]) == expected
    assert all(p == "cubli_mj" or p.startswith("cubli_mj.") for p in setuptools["packages"])
    assert setuptools["package-data"]["cubli_mj.models"] == ["*.toml", "generated/*.xml", "generated/*.urdf",
                                                                 "sweeps/*.toml"]
