"""A centre-of-mass offset of the MuJoCo Cubli only ([structure] com_offset), the construction imperfection of
Bobrow 9.1 with which the real Cubli balanced ~4 deg off q_u; the controllers keep the nominal plant."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import cubli_mj
from cubli_mj.controllers.cubli import make_gains
from cubli_mj.params import ParamError
from cubli_mj.robots.cubli import builder, conventions, plant
from cubli_mj.robots.cubli.plant import CubliPlant

GENERATED = Path(__file__).resolve().parents[1] / "models" / "generated" / "cubli.xml"


def _with_offset(params, tilt_deg, azimuth_deg=0.0):
    return params.with_overrides(
        {"structure.com_offset": conventions.com_offset_for_tilt(params, tilt_deg, azimuth_deg).tolist()})


def test_default_is_zero_and_the_model_unchanged(cubli_params):
    assert cubli_params.structure.com_offset == (0.0, 0.0, 0.0)
    assert builder.to_xml(cubli_params) == GENERATED.read_text()
    with pytest.raises(ParamError) as info:
        plant.load(None, ["structure.com_offset=[0.01, 0]"])
    assert "structure.com_offset" in str(info.value) and "three finite numbers" in str(info.value)
    assert plant.load(None, ["structure.com_offset=[0.01, 0, -2e-3]"]).structure.com_offset == (0.01, 0.0, -2e-3)


def test_only_the_built_structure_sees_the_offset(cubli, cubli_params):
    p = _with_offset(cubli_params, 4.0, 30.0)
    assert CubliPlant.from_params(p) == CubliPlant.from_params(cubli_params)
    assert make_gains(p, "velocity") == make_gains(cubli_params, "velocity")
    assert cubli.make_controller("nonlinear", p).plant == CubliPlant.from_params(cubli_params)
    m0, m1 = builder.compile_model(cubli_params), builder.compile_model(p)
    moved = m1.body_ipos - m0.body_ipos
    s = m1.body("cubli").id
    assert np.allclose(moved[s], p.structure.com_offset, rtol=0, atol=1e-15)
    assert np.abs(np.delete(moved, s, axis=0)).max() == 0.0  # the wheels' inertials are where they were
    assert np.array_equal(m1.body_inertia, m0.body_inertia) and np.array_equal(m1.body_mass, m0.body_mass)
    assert np.array_equal(m1.geom_pos, m0.geom_pos)  # the drawn cube stays put
    for check in (cubli_mj.crosscheck, cubli_mj.linearize):  # they compare MuJoCo with the nominal analytic model
        with pytest.raises(ParamError) as info:
            check("cubli", p)
        assert "structure.com_offset" in str(info.value)


@pytest.mark.parametrize("tilt_deg, azimuth_deg", [(4.0, 0.0), (4.0, 30.0), (-2.5, 200.0)])
def test_offset_moves_the_static_equilibrium_by_the_tilt(cubli_params, tilt_deg, azimuth_deg):
    """At q_u MuJoCo's total centre of mass leans exactly tilt_deg off the vertical; for azimuth 0 the zero-torque
    equilibrium (at rest, no motor torque) is q_ne = q_tilted(tilt) (4.139): qacc = 0 there."""
    p = _with_offset(cubli_params.with_overrides({"friction.enabled": False}), tilt_deg, azimuth_deg)
    model = builder.compile_model(p)
    data = mujoco.MjData(model)
    data.qpos[:4] = conventions.q_upright()
    mujoco.mj_forward(model, data)
    com = data.subtree_com[model.body("cubli").id]
    assert math.degrees(math.acos(com[2] / np.linalg.norm(com))) == pytest.approx(abs(tilt_deg), abs=1e-9)
    upright_acc = np.abs(data.qacc[:3]).max()
    assert upright_acc > 1.0  # q_u is no longer an equilibrium (3.4 rad/s^2 at 4 deg)
    if azimuth_deg == 0.0:
        data.qpos[:4] = conventions.q_tilted(math.radians(tilt_deg))
        mujoco.mj_forward(model, data)
        assert np.abs(data.qacc).max() < 1e-10  # measured 8e-15 rad/s^2 (3.4 rad/s^2 at q_u)


def test_nonlinear_settles_at_the_offset_equilibrium(cubli, cubli_params):
    """The 9.1 situation: the controller's model and reference are nominal (q_u), the plant's centre of mass is
    off. With wheel-velocity feedback (6.28) the Cubli finds the true equilibrium, tilted by the predicted angle,
    at rest with the wheels at a constant speed. There the motor torque only cancels the wheel friction, so the
    feedback linearization's nominal gravity torque K sin(phi) (K = m_c g |r_c|, about a horizontal axis, where
    I_bar's eigenvalue is I_tilt) must be cancelled by I_bar u: with u = 2 k_p tan(phi/2) - k_dw |omega_w| along
    that axis, |omega_w| = (2 k_p tan(phi/2) + omega_n0^2 sin(phi)) / k_dw, omega_n0^2 = K / I_tilt (unlike the
    q_ne case of Fig. 64, where the model is right and only 2 k_p tan(phi/2) / k_dw is needed)."""
    tilt = 2.0
    p = _with_offset(cubli_params, tilt, 30.0)
    sim = cubli.make_simulation(p, cubli.make_controller("nonlinear", p))
    sim.set_state(*conventions.initial_state(0.0))
    traj = sim.run(10.0)
    assert not traj.diverged
    final_tilt = math.degrees(conventions.tilt_of(traj.qpos[-1]))
    assert final_tilt == pytest.approx(tilt, abs=2e-3)  # measured within 1e-4 deg
    g = make_gains(p, "velocity")
    P = CubliPlant.from_params(p)
    phi = math.radians(tilt)
    w_ss = (2 * g.kp * math.tan(phi / 2) + P.gravity_stiffness / P.I_tilt * math.sin(phi)) / g.kdw
    assert np.linalg.norm(traj.qvel[-1, 3:]) == pytest.approx(w_ss, rel=2e-3)  # 468.4 rad/s; measured 468.6
    assert abs(traj.qvel[-1, 3:] @ conventions.DIAGONAL) < 1e-3 * w_ss  # the wheel momentum is horizontal
    assert np.abs(traj.qvel[-1, :3]).max() < 1e-3  # at rest
