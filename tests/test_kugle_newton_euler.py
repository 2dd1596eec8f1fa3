"""The Kugle's Newton-Euler model in maximal coordinates (cubli_mj/robots/kugle/newton_euler.py): it equals the
thesis's Ch. 5 model where that is exact (no wheel inertia), does not depend on how the locked body is split into
the body proper and the spinning elements, differs from Ch. 5 at rest once the wheels have inertia (the cross
term), conserves energy, and its velocity-product terms G' v are the time derivative of G along the motion."""

import dataclasses

import numpy as np
import pytest

from cubli_mj import quaternion as quat
from cubli_mj.integrate import rk4_step
from cubli_mj.robots.kugle import newton_euler as ne
from cubli_mj.robots.kugle import plant as kugle_plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.crosscheck import random_states

LAYOUTS = [False, True]  # lumped, drivetrain
LAYOUT_IDS = ["lumped", "drivetrain"]


@pytest.fixture(scope="module")
def P():
    return kugle_plant.KuglePlant.from_params(kugle_plant.load())


def relative(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


def moving_state(P):
    """Tilted 0.25 rad, rolling and turning about all three body axes."""
    return KugleAnalytic(P).state((0.1, -0.2), quat.from_axis_angle([1.0, 0.4, 0.0], 0.25), (0.6, -0.4),
                                  (0.8, -0.5, 1.5))


@pytest.mark.parametrize("drivetrain", LAYOUTS, ids=LAYOUT_IDS)
def test_without_wheel_inertia_it_is_the_thesis_model(P, drivetrain):
    P0 = dataclasses.replace(P, J_ow=0.0, J_m=0.0, J_g=0.0)
    analytic = KugleAnalytic(P0)
    errors = [relative(ne.accelerations(P0, x, tau, drivetrain), analytic.accelerations(x, tau))
              for x, tau, _ in random_states(analytic, 50, seed=11, speed=1.0, tilt=0.35)]
    assert max(errors) < 1e-10


@pytest.mark.parametrize("drivetrain", LAYOUTS, ids=LAYOUT_IDS)
def test_the_split_of_the_locked_body_does_not_matter(P, drivetrain):
    default = ne.default_layout(P, drivetrain)
    other = ne.mass_layout(P, drivetrain, wheel_mass=0.6, wheel_offset=0.02, transverse=1.3, rotor_mass=0.35,
                           rotor_offset=0.07)
    assert abs(other.body_mass - default.body_mass) > 0.9
    assert np.abs(other.body_inertia - default.body_inertia).max() > 5e-3
    for layout in (default, other):  # the locked totals are the thesis's M_b, p_COM, J_b
        masses = [layout.body_mass, *(e.mass for e in layout.elements)]
        centres = [layout.body_com, *(e.centre for e in layout.elements)]
        inertias = [layout.body_inertia, *(e.inertia(P.shaft_axes[e.shaft]) for e in layout.elements)]
        assert sum(masses) == pytest.approx(P.M_b, rel=1e-14)
        assert np.allclose(sum(m * c for m, c in zip(masses, centres)) / P.M_b, P.p_COM, rtol=0, atol=1e-15)
        locked = sum(J + ne._parallel_axis(m, c - P.p_COM) for m, c, J in zip(masses, centres, inertias))
        assert np.allclose(locked, P.J_b, rtol=0, atol=1e-13)
    errors = [relative(ne.accelerations(P, x, tau, drivetrain, other), ne.accelerations(P, x, tau, drivetrain))
              for x, tau, _ in random_states(KugleAnalytic(P), 10, seed=5, speed=1.0, tilt=0.35)]
    assert max(errors) < 1e-10


def test_an_unphysical_remainder_is_refused(P):
    with pytest.raises(ValueError, match="body proper's inertia"):
        ne.mass_layout(P, transverse=2000.0)  # the wheels' transverse inertia would exceed J_b
    with pytest.raises(ValueError, match="M_b"):
        ne.mass_layout(P, wheel_mass=P.M_b / 2)


def test_a_unit_gear_makes_the_drivetrain_the_lumped_wheel(P):
    P1 = dataclasses.replace(P, n_gear=1.0)
    x, tau = moving_state(P1), np.array([0.3, -0.5, 1.0])
    assert relative(ne.accelerations(P1, x, tau, drivetrain=True), ne.accelerations(P1, x, tau)) < 1e-12
    assert relative(ne.accelerations(P, x, tau, drivetrain=True), ne.accelerations(P, x, tau)) > 1e-3


@pytest.mark.parametrize("drivetrain", LAYOUTS, ids=LAYOUT_IDS)
def test_the_cross_term_changes_the_accelerations_at_rest(P, drivetrain):
    analytic = KugleAnalytic(P)
    x = analytic.state(q=quat.from_axis_angle([0.3, 1.0, 0.0], 0.2))
    tau = np.array([0.8, -0.3, 0.5])
    # at rest the thesis's substitution force vanishes, so what is left is the cross term in the mass matrix
    assert relative(ne.accelerations(P, x, tau, drivetrain), analytic.accelerations(x, tau)) > 1e-6
    P0 = dataclasses.replace(P, J_ow=0.0, J_m=0.0, J_g=0.0)
    assert relative(ne.accelerations(P0, x, tau, drivetrain), KugleAnalytic(P0).accelerations(x, tau)) < 1e-12


@pytest.mark.parametrize("drivetrain, seconds", [(False, 2.0), (True, 0.5)], ids=LAYOUT_IDS)
def test_energy_is_conserved_without_torque(P, drivetrain, seconds):
    def derivative(x, tau):
        return np.concatenate([x[6:], ne.accelerations(P, x, tau, drivetrain)])

    x = x0 = moving_state(P)
    for _ in range(int(round(seconds / 1e-3))):
        x = rk4_step(derivative, x, np.zeros(3), 1e-3)
    assert quat.angle_between(x[2:6], x0[2:6]) > 0.1 and np.abs(ne.wheel_rates(P, x)).max() > 1.0  # it moved
    E0 = ne.energy(P, x0, drivetrain)
    assert abs(ne.energy(P, x, drivetrain) - E0) / abs(E0) < 1e-8


@pytest.mark.parametrize("drivetrain", LAYOUTS, ids=LAYOUT_IDS)
def test_velocity_products_are_the_time_derivative_of_G(P, drivetrain):
    layout = ne.default_layout(P, drivetrain)
    x = moving_state(P)
    R, v, thetad, G = ne.body_velocities(layout, x)
    assert np.abs(G @ v).max() < 1e-13  # the mapped velocities are admissible
    assert np.allclose(thetad, KugleAnalytic(P).wheel_rates(x), rtol=0, atol=1e-12)  # no-slip rows = (4.35)
    w = R @ KugleAnalytic.body_angular_velocity(x)  # G depends on the configuration through R only

    def turned(h):  # R after h seconds of the motion (to first order, enough for a central difference)
        return quat.to_matrix(quat.from_axis_angle(w, h * np.linalg.norm(w))) @ R

    h = 1e-5
    fd = (ne.constraint_jacobian(layout, turned(h)) - ne.constraint_jacobian(layout, turned(-h))) @ v / (2 * h)
    exact = ne.velocity_products(layout, R, v)
    assert np.abs(exact).max() > 1.0
    assert np.abs(fd - exact).max() < 1e-8 * np.abs(exact).max()
