"""dm_control.mjcf, imported without the GLFW display warning (the builders never render)."""

import warnings

with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*DISPLAY.*")
    from dm_control import mjcf  # noqa: F401  (re-exported)

__all__ = ["mjcf"]
