"""dm_control.mjcf, imported without the GLFW display warning (the builders never render)."""

import warnings

with warnings.catch_warnings():
    warnings.filterwarnings("ignore", message=".*DISPLAY.*")
    from dm_control import mjcf  # noqa: F401  (re-exported)

__all__ = ["mjcf"]


def scene_root(model: str, timestep: float, integrator: str, gravity: float, floor_tiles: int) -> "mjcf.RootElement":
    """What every robot's MJCF starts with: angles in radians, no inertia from the geoms (every mass property is an
    explicit inertial from the parameter file; the geoms only draw), the physics step and integrator, gravity
    ``gravity`` [m/s^2] along -z, the headlight, and the floor's checker material of ``floor_tiles`` squares a
    side."""
    root = mjcf.RootElement(model=model)
    root.compiler.angle = "radian"
    root.compiler.inertiafromgeom = "false"
    root.option.timestep = timestep
    root.option.integrator = integrator
    root.option.gravity = [0.0, 0.0, -gravity]
    root.visual.headlight.ambient = [0.4, 0.4, 0.4]
    root.asset.add("texture", name="grid", type="2d", builtin="checker", width=256, height=256,
                   rgb1=[0.85, 0.85, 0.85], rgb2=[0.75, 0.75, 0.75])
    root.asset.add("material", name="floor", texture="grid", texrepeat=[floor_tiles, floor_tiles])
    return root
