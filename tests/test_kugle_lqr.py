"""The Kugle's balance LQR (App. P) and velocity LQR (App. Q, App. R): gains computed from the analytic model's
linearization against the printed (P.34), (Q.19)/(Q.20), (Q.16) and (Q.22), and closed loops on
KugleAnalytic.simulate at 200 Hz (RK4 step = the 5 ms torque hold).

Where a printed number is not reproduced the test pins ours and says why:

* (P.34) holds to every printed digit with J_bx = 4.161, J_by = 4.173 (the Kugle-MATLAB labelling that (J.7)
  also needs, kugle-digest §10 item 1). With Table 2.1's labelling the omega_x / omega_y columns move:
  7.9458 (printed 7.936) and 6.8728 (printed 6.881), i.e. the two printed values belong to the swapped axes.
  The exact J_w (3.1946e-3) or Table 2.1's rounded 3.19e-3 makes no difference at the printed digits.
* (Q.19): the y-row q1 entry is -78.9846 with the swapped labelling (printed -78.99; 0.005 off, the only entry
  outside its printed digit); everything else, (Q.20), (Q.16) and (Q.22) hold to the printed digits. (Q.22)
  holds with either labelling (the two rows exchange 9.2865/9.2937 etc., which round alike).
"""

import math

import numpy as np
import pytest

from cubli_mj.controllers.kugle import lqr
from cubli_mj.controllers.kugle.smc import euler_from_quaternion, quaternion_from_euler
from cubli_mj.robots.kugle import plant
from cubli_mj.robots.kugle.analytic import KugleAnalytic
from cubli_mj.robots.kugle.plant import KuglePlant

SWAPPED = ("body.inertia_x=4.161", "body.inertia_y=4.173")  # digest §10 item 1
DT = 0.005  # 200 Hz, torque held 5 ms


@pytest.fixture(scope="module")
def P():
    return KuglePlant.from_params(plant.load())


@pytest.fixture(scope="module")
def P_swapped():
    return KuglePlant.from_params(plant.load(None, SWAPPED))


@pytest.fixture(scope="module")
def model(P):
    return KugleAnalytic(P)


def within_print(value, printed):
    """|value - printed| within half a unit of the printed number's last digit (as printed in the module)."""
    s = f"{printed}"
    decimals = len(s.split(".")[1]) if "." in s else 0
    return abs(value - printed) <= 0.5 * 10.0**-decimals + 1e-9


def assert_matches_print(K, printed, decimals):
    for i in range(printed.shape[0]):
        for j in range(printed.shape[1]):
            d = decimals[j] if np.ndim(decimals) else decimals
            assert abs(K[i, j] - printed[i, j]) <= 0.5 * 10.0**-d + 1e-9, ((i, j), K[i, j], printed[i, j])


# --- App. P --------------------------------------------------------------------------------------------------

def test_balance_model_is_P24_P25(P_swapped):
    A_e, B_e = lqr.balance_model(P_swapped)
    A, B = KugleAnalytic(P_swapped).linearize()
    np.testing.assert_allclose(A_e[:3, :3], 0, atol=1e-12)
    np.testing.assert_allclose(A_e[:3, 3:], 0.5 * np.eye(3))
    # omega_e' = 2 (J.7) q rows: diag(2 * 14.05, 2 * 14.02, 0); no damping without friction
    np.testing.assert_allclose(np.diag(A_e[3:, :3]), [2 * A[9, 3], 2 * A[10, 4], 0.0], atol=1e-9)
    assert abs(A_e[3, 0] - 28.10) < 0.01 and abs(A_e[4, 1] - 28.03) < 0.01
    np.testing.assert_allclose(A_e[3:, 3:], 0, atol=1e-7)
    np.testing.assert_allclose(B_e[3:], 2 * B[9:12], atol=1e-12)
    np.testing.assert_allclose(B_e[:3], 0, atol=1e-12)


def test_gains_reproduce_P34_with_the_swapped_inertia(P_swapped):
    G = lqr.balance_gains(P_swapped)
    K = G.K
    assert_matches_print(K[:, [0, 1]], lqr.P34[:, [0, 1]], 1)  # 129.6, 112.2 (and -64.80 to 1 decimal)
    assert abs(K[1, 0] - (-64.80)) <= 0.005 and abs(K[2, 0] - (-64.80)) <= 0.005
    assert_matches_print(K[:, 2:], lqr.P34[:, 2:], 3)
    # pinned at full precision
    np.testing.assert_allclose(K[0], [129.6079, 0, -2.5820, 7.9360, 0, -0.3593], atol=1e-4)
    np.testing.assert_allclose(K[1], [-64.8039, 112.2437, -2.5820, -3.9680, 6.8813, -0.3593], atol=1e-4)
    ev = G.closed_loop_poles()
    assert ev.real.max() < -6.0
    np.testing.assert_allclose(np.sort(ev.real), [-8.7804, -8.3424, -8.3424, -8.3317, -8.3317, -6.0825], atol=1e-3)


def test_P34_with_the_table_2_1_labelling(P):
    """Table 2.1's J_bx = 4.173, J_by = 4.161: the omega_x and omega_y gains no longer match their print."""
    K = lqr.balance_gains(P).K
    assert K[0, 3] == pytest.approx(7.9458, abs=1e-4) and not within_print(K[0, 3], 7.936)
    assert K[1, 4] == pytest.approx(6.8728, abs=1e-4) and not within_print(K[1, 4], 6.881)
    assert within_print(K[0, 0], 129.6) and within_print(K[1, 1], 112.2) and within_print(K[0, 2], -2.582)


def test_balance_lqr_settles_roll_and_pitch(P, model):
    c = lqr.BalanceLQR(P)
    x0 = model.state(q=quaternion_from_euler(math.radians(5), math.radians(-5), math.radians(5)))
    traj = model.simulate(x0, DT, 600, torque=c)  # 3 s
    t = np.arange(601) * DT
    e = np.degrees(euler_from_quaternion(traj[:, 2:6]))
    tilt = np.abs(e[:, :2]).max(axis=1)
    settle = t[np.nonzero(tilt > 0.1)[0][-1] + 1]
    assert settle < 0.8  # 0.645 s to stay within 0.1 deg of upright in roll and pitch
    assert tilt[t >= 2.0].max() < 1e-4
    assert abs(e[-1, 2]) < 0.01  # yaw too (q_e3 weight 1)
    # the translation is not controlled: the ball keeps the velocity it picked up (App. Q's motivation)
    assert np.linalg.norm(traj[-1, 6:8]) > 0.1
    c.reset()
    tau = c(0.0, x0)
    assert np.all(np.abs(tau) <= P.tau_limit) and np.any(np.abs(tau) == P.tau_limit)  # saturated at 5 deg


def test_balance_lqr_interface(P, model):
    c = lqr.BalanceLQR(P)
    d = c.gains.as_dict()
    assert d["name"] == "balance_lqr" and len(d["K"]) == 3 and d["Q_diag"] == list(lqr.BALANCE_Q)
    assert d["R_diag"] == [0.05] * 3
    assert np.allclose(c(0.0, model.state()), 0.0, atol=1e-12)  # upright at rest: tau_ss = 0, x_e = 0
    x = model.state(q=quaternion_from_euler(0.01, 0, 0))
    tau = c(0.0, x)
    np.testing.assert_allclose(tau, -c.gains.K @ c.x_e, atol=1e-9)
    assert c.x_e[0] == pytest.approx(math.sin(0.005))
    c.reset()
    assert np.all(c.tau == 0)
    with pytest.raises(ValueError):
        lqr.BalanceLQR(P, gains=lqr.velocity_gains(P))


# --- App. Q --------------------------------------------------------------------------------------------------

def test_velocity_model_reproduces_Q19_Q20_Q16(P_swapped):
    A, B = lqr.velocity_model(P_swapped)
    np.testing.assert_allclose(A[:4, 4:8], np.eye(4), atol=1e-9)
    np.testing.assert_allclose(A[:4, :4], 0, atol=1e-9)
    np.testing.assert_allclose(A[:4, 8:], 0, atol=1e-9)
    np.testing.assert_allclose(A[8:], 0, atol=1e-9)
    printed = {(4, 3): 79.08, (4, 7): 21.09, (4, 9): -64.55, (5, 2): -78.99, (5, 6): -21.06, (5, 8): 64.46,
               (6, 2): -37.50, (6, 6): -12.25, (6, 8): 37.50, (7, 3): -37.50, (7, 7): -12.25, (7, 9): 37.50}
    mask = np.zeros((10, 10), dtype=bool)
    for (i, j), v in printed.items():
        mask[i, j] = True
        if (i, j) == (5, 2):
            assert A[i, j] == pytest.approx(-78.9846, abs=1e-3)  # printed -78.99: see the module docstring
        else:
            assert within_print(A[i, j], v), ((i, j), A[i, j], v)
    assert np.abs(A[4:8][~mask[4:8]]).max() < 1e-6
    # steady tilt-to-acceleration c_q = 79.08 - 64.55 = 14.53 (S.10)
    assert A[4, 3] + A[4, 9] == pytest.approx(14.53, abs=0.005)
    Bp = {(4, 1): -10.54, (5, 0): 10.53, (6, 0): 6.13, (7, 1): 6.13, (8, 0): 0.50, (9, 1): 0.50}
    for (i, j), v in Bp.items():
        assert abs(B[i, j] - v) <= 0.005 + 1e-6, ((i, j), B[i, j], v)
    assert abs(B[6, 0] - 6.125) < 1e-6  # = K (6) + eta/eps (6.25) halves: 6.13 rounded half up
    ev = np.sort(np.linalg.eigvals(A).real)
    np.testing.assert_allclose(ev, [-6.25, -6.25, -6.0, -6.0, 0, 0, 0, 0, 0, 0], atol=1e-6)  # (Q.16), 6 zeros


@pytest.mark.parametrize("labelling", ["swapped", "table"])
def test_velocity_gains_reproduce_Q22(labelling, P, P_swapped):
    G = lqr.velocity_gains(P_swapped if labelling == "swapped" else P)
    assert_matches_print(G.K, lqr.Q22, 2)
    assert G.closed_loop_poles().real.max() < -1.2
    if labelling == "swapped":
        np.testing.assert_allclose(G.K[0, [1, 2, 5, 6, 8]], [-1.0, 9.2865, -1.5607, 3.5079, 4.7758], atol=1e-4)
        np.testing.assert_allclose(G.K[1, [0, 3, 4, 7, 9]], [1.0, 9.2937, 1.5610, 3.5136, 4.7762], atol=1e-4)


@pytest.fixture(scope="module")
def velocity_gains_nominal(P):
    return lqr.velocity_gains(P)


def test_velocity_lqr_tracks_a_velocity_step(P, model, velocity_gains_nominal):
    c = lqr.VelocityLQR(P, gains=velocity_gains_nominal,
                        velocity_reference=lambda t: (0.3, 0.0) if t >= 1.0 else (0.0, 0.0))
    traj = model.simulate(model.state(), DT, 1400, torque=c)  # 7 s
    t = np.arange(1401) * DT
    v = traj[:, 6:8]
    late = t >= 4.0  # 3 s after the step
    assert np.abs(v[late, 0] - 0.3).max() < 0.002
    assert np.abs(v[:, 1]).max() < 1e-9
    # non-minimum phase: the ball first rolls backwards a little before accelerating (Fig. 14.5)
    assert v[(t > 1.0) & (t < 1.3), 0].min() < -1e-3
    tilt = np.degrees(euler_from_quaternion(traj[:, 2:6]))[:, 1]
    assert np.abs(tilt).max() < 3.5 and abs(tilt[-1]) < 0.01  # leans up to 3.08 deg to accelerate, upright at speed


def test_velocity_lqr_holds_position_after_a_push(P, model, velocity_gains_nominal):
    c = lqr.VelocityLQR(P, gains=velocity_gains_nominal)
    taus = []
    traj = model.simulate(model.state(velocity=(0.3, -0.2)), DT, 1200,
                          torque=lambda t, x: taus.append(c(t, x)) or taus[-1])  # push: 0.36 m/s, 6 s
    t = np.arange(1201) * DT
    r = np.linalg.norm(traj[:, 0:2], axis=1)
    assert r.max() < 0.25  # 0.229 m largest excursion
    assert r[t >= 4.0].max() < 0.005  # back within 5 mm of the latched position after 4 s
    assert r[-1] < 0.001
    assert np.abs(np.degrees(euler_from_quaternion(traj[:, 2:6]))[:, :2]).max() < 5.0
    assert np.abs(taus).max() <= P.tau_limit


def test_velocity_lqr_is_heading_independent(P, model, velocity_gains_nominal):
    """App. R: rotated 90 deg in yaw, a forward (heading-frame x) command moves the ball along inertial +y."""
    c = lqr.VelocityLQR(P, gains=velocity_gains_nominal, velocity_reference=(0.2, 0.0))
    x0 = model.state(q=quaternion_from_euler(0.0, 0.0, math.pi / 2))
    traj = model.simulate(x0, DT, 800, torque=c)  # 4 s
    np.testing.assert_allclose(traj[-1, 6:8], [0.0, 0.2], atol=0.005)
    yaw = np.degrees(euler_from_quaternion(traj[:, 2:6]))[:, 2]
    assert np.abs(yaw - 90.0).max() < 0.5  # the heading is left where it is


def test_velocity_lqr_interface(P, model, velocity_gains_nominal):
    c = lqr.VelocityLQR(P, gains=velocity_gains_nominal, omega_ref_limit=0.1, tilt_ref_limit=math.radians(2))
    d = c.gains.as_dict()
    assert d["name"] == "velocity_lqr" and d["state"] == list(lqr.VELOCITY_STATE_NAMES)
    assert np.allclose(c(0.0, model.state()), 0.0, atol=1e-9)
    tau = c(0.005, model.state(position=(0.5, 0.0), velocity=(1.0, 0.0)))  # position ref was latched at 0
    assert np.abs(c.omega_ref).max() <= 0.1 + 1e-12 and np.all(np.abs(tau) <= P.tau_limit)
    assert c.x_ve[0] == pytest.approx(0.5) and c.x_ve[4] == pytest.approx(1.0)
    c.reset()
    assert c.position_ref is None and np.all(c.q_tilt_ref == [1, 0, 0, 0])
    with pytest.raises(ValueError):
        lqr.VelocityLQR(P, gains=lqr.balance_gains(P))
