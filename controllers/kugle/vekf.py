"""Jespersen's velocity EKF (VEKF) for the Kugle ballbot (thesis App. N), numpy only.

A 7-state extended Kalman filter (N.11)/(N.35)

    x = [ ^I xdot, ^I ydot [m/s],  ^I xddot, ^I yddot [m/s^2],  ^IMU b_acc (3) [m/s^2] ]

fusing the wheel-encoder tick differences with the accelerometer, given the QEKF's attitude ^K_B q and its
derivative ^K_B qdot (App. M). The ball position is *not* a VEKF state (N.1: "the only purpose of the VEKF is
to estimate the velocity"); :attr:`VEKF.position` is the forward-Euler integral of the estimated velocity, the
"numerical integration of the kinematics" the thesis uses as its position estimate (Ch. 10, §7.2).

Algorithm (App. N.7), one :meth:`VEKF.update` per sample, Delta t = 5 ms (200 Hz):

Prediction (N.38)-(N.44)
    v- = v + dt a,  a- = a,  b- = b;   F = [[I_2, dt I_2, 0], [0, I_2, 0], [0, 0, I_3]]        (N.20)/(N.43)
    P- = F P F^T + Q,  Q = blkdiag(sigma_v I_2 = 0, dt^2 sigma_a I_2, dt^2 Sigma_bias)          (N.63)/(N.65)

Measurements
    z_enc = i_ticks[k] - i_ticks[k-1]                                                        (N.45)
    z_enc_hat = n_ticks/(2 pi) dt W~ Phi(q)^T (Gamma(q) (1/r_k) [0, -ydot, xdot, 0]^T - 2 qdot)
              = n_ticks/(2 pi) dt theta_dot   (the inverse kinematics (4.35))                (N.21)/(N.47)
    z_acc_hat = vee Phi(q)^T Gamma(q) ^[xddot, yddot, g]^T + b_acc                           (N.10)/(N.22)/(N.48)
        (the IMU's acceleration is taken as the ball's horizontal acceleration (N.9); no tilt/rotation terms)
    H = [[H_ev, 0_{3x2}, 0_{3x3}], [0_{3x2}, H_aa, I_3]]                                      (N.24)/(N.52)*
    H_ev = n_ticks/(2 pi) dt W~ Phi(q)^T Gamma(q) (1/r_k) [[0,0],[0,-1],[1,0],[0,0]]         (N.25)/(N.50)
    H_aa = vee Phi(q)^T Gamma(q) [[0,0],[1,0],[0,1],[0,0]]                                   (N.26)/(N.51)*
    R = blkdiag(Sigma_enc, Sigma_acc) + T_q Sigma_q T_q^T + T_qd Sigma_qd T_qd^T             (N.27)-(N.34)/(N.58)
    T_eq  = n_ticks/pi dt W~ ((1/r_k) Phi(q)^T Phi([0, -ydot, xdot, 0]) - Gamma(qdot) I*)    (N.31)/(N.53)*
    T_aq  = 2 vee Phi(q)^T Phi([0, xddot, yddot, g])                                         (N.32)/(N.54)
    T_eqd = -n_ticks/pi dt W~ Phi(q)^T                                                       (N.33)/(N.55)
    S = H P- H^T + R;  K = P- H^T S^-1;  x = x- + K (z - z_hat);  P = (I - K H) P-           (N.59)-(N.62)
  (* repaired: (N.24)/(N.52) print 3 x 3 zero blocks, they are 3 x 2; (N.31)/(N.53) print Gamma(q) I*, the
  derivative of -2 q* o qdot with respect to q is -2 Gamma(qdot) I*, so it is Gamma(qdot) I*.)

Encoders (N.1)-(N.7): i_ticks = round(n_ticks/(2 pi) theta), rounding half away from zero (N.3)
(:func:`encoder_ticks`); n_ticks = 4 * 4096 * 13/3 = 70997.33 edges per wheel revolution (§2.2, Table 2.1,
:attr:`KuglePlant.n_ticks`). The quantization error of a difference is at most 1 tick, taken as 3 sigma:
Sigma_enc = (1/3)^2 I_3 = I_3/9 (N.7).

Tuning: Sigma_acc = the QEKF's (MTi-200 (M.19)); Sigma_enc = I/9 (N.7); sigma_v = 0 (N.65);
P0 = diag(1e-1 I_2, 1e-2 I_2, 1e-9 I_3) (N.37); zero initial state (N.36). The thesis gives **no number** for
sigma_a or Sigma_bias: the defaults here, ``sigma2_acc = 100`` [(m/s^3)^2; (N.63) uses dt^2 sigma_a, i.e. a
per-sample acceleration random-walk step of dt sqrt(sigma_a) = 0.05 m/s^2] and ``cov_acc_bias = 1e-6 I``
[(m/s^3)^2, step 5e-6 m/s^2] are ASSUMED (ours).

Timing: z_enc is a backward difference over [t_k - dt, t_k] (N.45) while (N.5)/(N.21) model it with the rate
at t_k, so the estimate is effectively the mid-sample velocity v(t_k - dt/2): a half-sample lag of a dt/2
(5e-3 m/s at 2 m/s^2). We keep the thesis's model.
"""

from __future__ import annotations

import numpy as np

from cubli_mj.controllers.kugle.qekf import DEVEC, DT, I_CONJ, SIGMA_ACC_MTI, Gamma, Phi

SIGMA2_ENC = 1.0 / 9.0          # (N.7) [tick^2]
SIGMA2_ACC_ASSUMED = 100.0      # sigma_a of (N.12)/(N.63): not given in the thesis (ASSUMED)
SIGMA2_ACC_BIAS_ASSUMED = 1e-6  # Sigma_bias of (N.13)/(N.63): not given in the thesis (ASSUMED)
P0_DIAG = np.array([1e-1, 1e-1, 1e-2, 1e-2, 1e-9, 1e-9, 1e-9])   # (N.37)


def encoder_ticks(theta, n_ticks: float) -> np.ndarray:
    """(N.1)/(N.3): i_ticks = sgn(x) floor(|x| + 0.5), x = n_ticks/(2 pi) theta (theta [rad], elementwise)."""
    x = np.asarray(theta, dtype=float) * (n_ticks / (2.0 * np.pi))
    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)


def inverse_kinematics(W_tilde, r_k: float, q, dq, velocity) -> np.ndarray:
    """theta_dot = W~ Phi(q)^T (Gamma(q) (1/r_k) [0, -ydot, xdot, 0] - 2 qdot) (4.35) [rad/s]."""
    xd, yd = velocity
    q = np.asarray(q, dtype=float)
    return W_tilde @ Phi(q).T @ (Gamma(q) @ np.array([0.0, -yd, xd, 0.0]) / r_k - 2.0 * np.asarray(dq, dtype=float))


class VEKF:
    """The thesis's velocity EKF (App. N); see the module docstring.

    Constructor: ``W_tilde`` (3 x 4, theta_dot = W~ ^B omega~_{K'<-B}, (4.32); :attr:`KuglePlant.W_tilde`),
    ``r_k`` [m], ``n_ticks`` [edges per wheel revolution], ``g`` [m/s^2], ``dt`` [s] (5 ms), ``cov_acc``
    [(m/s^2)^2], ``sigma2_enc`` [tick^2] (1/9), ``sigma2_acc`` (sigma_a, ASSUMED), ``cov_acc_bias``
    (Sigma_bias, ASSUMED), ``sigma_v`` (0, (N.65)), ``P0`` (N.37). :meth:`from_plant` fills the geometry from a
    :class:`~cubli_mj.robots.kugle.plant.KuglePlant`.

    :meth:`update` ``(ticks, q, dq, accel, cov_q=None, cov_dq=None)``: the absolute encoder counts i_ticks (3,)
    [ticks] of wheels 0..2 (their difference to the previous call is the measurement (N.45); the first call
    after :meth:`reset` without ``ticks0`` only stores them), the QEKF's ^K_B q and ^K_B qdot, the accelerometer
    [m/s^2] in body coordinates, and optionally the QEKF's Sigma_q, Sigma_qdot (N.28)-(N.34) (zero if omitted).
    """

    n = 7

    def __init__(self, W_tilde, r_k: float, n_ticks: float, g: float = 9.82, dt: float = DT,
                 cov_acc=SIGMA_ACC_MTI, sigma2_enc: float = SIGMA2_ENC, sigma2_acc: float = SIGMA2_ACC_ASSUMED,
                 cov_acc_bias=SIGMA2_ACC_BIAS_ASSUMED, sigma_v: float = 0.0, P0=None):
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        self.W_tilde = np.array(W_tilde, dtype=float).reshape(3, 4)
        self.r_k = float(r_k)
        self.n_ticks = float(n_ticks)
        self.g = float(g)
        self.dt = float(dt)
        self.cov_acc = np.array(cov_acc, dtype=float).reshape(3, 3)
        self.sigma2_enc = float(sigma2_enc)
        cb = np.asarray(cov_acc_bias, dtype=float)
        self.cov_acc_bias = cb * np.eye(3) if cb.ndim == 0 else cb.reshape(3, 3)
        self.sigma2_acc = float(sigma2_acc)
        self.sigma_v = float(sigma_v)
        dt2 = self.dt**2
        self.Q = np.zeros((7, 7))                                  # (N.63)
        self.Q[:2, :2] = self.sigma_v * np.eye(2)
        self.Q[2:4, 2:4] = dt2 * self.sigma2_acc * np.eye(2)
        self.Q[4:, 4:] = dt2 * self.cov_acc_bias
        self.R_tilde = np.zeros((6, 6))                            # (N.27)
        self.R_tilde[:3, :3] = self.sigma2_enc * np.eye(3)
        self.R_tilde[3:, 3:] = self.cov_acc
        self.F = np.eye(7)                                         # (N.43)
        self.F[:2, 2:4] = self.dt * np.eye(2)
        P0 = P0_DIAG if P0 is None else np.asarray(P0, dtype=float)
        self._P0 = np.diag(P0) if P0.ndim == 1 else P0.copy()
        self.reset()

    @classmethod
    def from_plant(cls, plant, **kwargs) -> "VEKF":
        """Geometry, n_ticks and g from a KuglePlant (W~ (4.32), r_k, n_ticks (Table 2.1), g)."""
        return cls(plant.W_tilde, plant.r_k, plant.n_ticks, g=plant.g, **kwargs)

    # --- state ------------------------------------------------------------------------------------------------

    def reset(self, velocity=(0.0, 0.0), acceleration=(0.0, 0.0), bias=(0.0, 0.0, 0.0), position=(0.0, 0.0),
              ticks0=None, P0=None) -> None:
        """(N.36)/(N.37): zero velocity, acceleration and bias by default; ``ticks0`` the current counts."""
        self.x = np.concatenate([np.asarray(velocity, dtype=float), np.asarray(acceleration, dtype=float),
                                 np.asarray(bias, dtype=float)])
        self._P = self._P0.copy() if P0 is None else (np.diag(P0) if np.ndim(P0) == 1 else np.array(P0, float))
        self._position = np.array(position, dtype=float)
        self._ticks = None if ticks0 is None else np.asarray(ticks0, dtype=float).copy()
        self.steps = 0

    @property
    def velocity(self) -> np.ndarray:
        """[^I xdot, ^I ydot], the ball centre's velocity [m/s]."""
        return self.x[:2].copy()

    @property
    def acceleration(self) -> np.ndarray:
        """[^I xddot, ^I yddot] [m/s^2]."""
        return self.x[2:4].copy()

    @property
    def bias(self) -> np.ndarray:
        """^IMU b_acc [m/s^2]."""
        return self.x[4:].copy()

    @property
    def position(self) -> np.ndarray:
        """[x, y] [m]: forward-Euler integral of the a-posteriori velocity (not a VEKF state, see module doc)."""
        return self._position.copy()

    @property
    def P(self) -> np.ndarray:
        """A-posteriori covariance (7 x 7), partitioned as (N.66)."""
        return self._P.copy()

    # --- models -----------------------------------------------------------------------------------------------

    def encoder_model(self, q, dq, velocity) -> np.ndarray:
        """(N.21)/(N.47): predicted tick difference over one sample."""
        return self.n_ticks / (2.0 * np.pi) * self.dt * inverse_kinematics(self.W_tilde, self.r_k, q, dq, velocity)

    def accelerometer_model(self, q, acceleration, bias) -> np.ndarray:
        """(N.22)/(N.48): vee(q* o [0, xddot, yddot, g] o q) + b_acc."""
        a = np.array([0.0, acceleration[0], acceleration[1], self.g])
        return DEVEC @ Phi(q).T @ Gamma(q) @ a + np.asarray(bias, dtype=float)

    def measurement_jacobian(self, q) -> np.ndarray:
        """H (N.24)/(N.50)-(N.52), 6 x 7."""
        c = self.n_ticks / (2.0 * np.pi) * self.dt
        A = Phi(q).T @ Gamma(q)
        H = np.zeros((6, 7))
        H[:3, :2] = c * self.W_tilde @ A @ np.array([[0.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 0.0]]) / self.r_k
        H[3:, 2:4] = DEVEC @ A @ np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
        H[3:, 4:] = np.eye(3)
        return H

    def noise_jacobians(self, q, dq, velocity, acceleration) -> tuple[np.ndarray, np.ndarray]:
        """(T_q, T_qdot) (N.29)-(N.33)/(N.53)-(N.57), each 6 x 4."""
        c2 = self.n_ticks / np.pi * self.dt
        Pq = Phi(q).T
        v = np.array([0.0, -velocity[1], velocity[0], 0.0])
        a = np.array([0.0, acceleration[0], acceleration[1], self.g])
        T_q = np.zeros((6, 4))
        T_q[:3] = c2 * self.W_tilde @ (Pq @ Phi(v) / self.r_k - Gamma(dq) @ I_CONJ)       # (N.53), repaired
        T_q[3:] = 2.0 * DEVEC @ Pq @ Phi(a)                                               # (N.54)
        T_dq = np.zeros((6, 4))
        T_dq[:3] = -c2 * self.W_tilde @ Pq                                                # (N.55)
        return T_q, T_dq

    # --- filter -----------------------------------------------------------------------------------------------

    def predict(self) -> None:
        """(N.38)-(N.44)."""
        self.x = self.F @ self.x
        self._P = self.F @ self._P @ self.F.T + self.Q

    def update(self, ticks, q, dq, accel, cov_q=None, cov_dq=None) -> None:
        """One sample (App. N.7); see the class docstring for the arguments and units."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        ticks = np.asarray(ticks, dtype=float)
        self.predict()
        v, a, b = self.x[:2], self.x[2:4], self.x[4:]
        H = self.measurement_jacobian(q)
        T_q, T_dq = self.noise_jacobians(q, dq, v, a)
        R = self.R_tilde.copy()                                                # (N.58)
        if cov_q is not None:
            R += T_q @ np.asarray(cov_q, dtype=float) @ T_q.T
        if cov_dq is not None:
            R += T_dq @ np.asarray(cov_dq, dtype=float) @ T_dq.T
        z_hat_acc = self.accelerometer_model(q, a, b)
        innov_acc = np.asarray(accel, dtype=float) - z_hat_acc
        if self._ticks is None:                                                # no difference yet: accel only
            H, R, innov = H[3:], R[3:, 3:], innov_acc
        else:
            z_enc = ticks - self._ticks                                        # (N.45)
            innov = np.concatenate([z_enc - self.encoder_model(q, dq, v), innov_acc])
        self._ticks = ticks.copy()
        P = self._P
        S = H @ P @ H.T + R                                                    # (N.59)
        K = np.linalg.solve(S, H @ P).T                                        # (N.60)
        self.x = self.x + K @ innov                                            # (N.61)
        self._P = (np.eye(7) - K @ H) @ P                                      # (N.62)
        self._P = 0.5 * (self._P + self._P.T)
        self._position = self._position + self.dt * self.x[:2]
        self.steps += 1
