/* The omniwheels' no-slip constraint of the Kugle's `exact` MuJoCo model (cubli_mj/robots/kugle/exact.py),
 * enforced exactly at every evaluation of the dynamics (every RK4 stage) as a constraint force in qfrc_applied.
 *
 * MuJoCo's joint velocities of that model are v = [xd, yd | w_B (3, body axes) | thetad_1..3 | phid_1..3], the
 * rotor rates phid only with the drivetrain. The constraints are rows of G(q) v = 0:
 *
 *   omniwheel i:  thetad_i - k a_i . w_B + (k / r_k) (b_iy xd - b_ix yd) = 0,   k = r_k / r_w,
 *                 i.e. thetad_i = k a_i . w_rel with w_rel = w_B - R^T w_K and the ball's rolling
 *                 w_K = (1/r_k) [-yd, xd, 0] (Kugle (4.6), (4.27)-(4.35)); a_i is the shaft axis in body axes,
 *                 b_i = R a_i the same axis in the world (MuJoCo's xaxis of the wheel hinge);
 *   rotor i:      phid_i - n thetad_i = 0 (the gear, n = n_gear), only with the drivetrain.
 *
 * Only the omniwheel rows depend on the configuration, through b_i, so Gdot v = (k / r_k) (bd_iy xd - bd_ix yd)
 * with bd_i = w x b_i (w = R w_B, the body's angular velocity in the world). The constraint force G^T lambda
 * makes the accelerations satisfy G a = -Gdot v - beta G v (beta: a Baumgarte rate against the integrator's
 * drift of G v):
 *
 *   a = a_0 + M^-1 G^T lambda,   (G M^-1 G^T) lambda = -Gdot v - beta G v - G a_0,
 *
 * with a_0 = M^-1 (qfrc_passive - qfrc_bias + qfrc_actuator + J^T xfrc_applied), MuJoCo's own unconstrained
 * accelerations at this stage (qacc_smooth). It runs as MuJoCo's control callback (mjfGeneric), after the
 * controller has set ctrl, so it calls mj_fwdActuation and mj_fwdAcceleration itself to have a_0 with this
 * stage's input; MuJoCo repeats both right after, now with the constraint force in qfrc_applied (which the model
 * reserves for it: disturbances push through xfrc_applied).
 *
 * The model carries its constants as <numeric name="kugle_exact_constraint" data="k 1/r_k beta n"> (n = 0: no
 * rotors). A model without that numeric is left untouched, so the function is safe as a global callback.
 */
#include <mujoco/mujoco.h>

#define CONSTANTS "kugle_exact_constraint"
#define MAX_DOF 16
#define MAX_ROWS 6

static int dof(const mjModel* m, const char* joint) {
  int id = mj_name2id(m, mjOBJ_JOINT, joint);
  return id < 0 ? -1 : m->jnt_dofadr[id];
}

/* The constraint rows G (rows x nv, row-major) and Gdot v at the current state; the number of rows, or -1 if
 * the model is not an exact Kugle. */
int kugle_exact_rows(const mjModel* m, const mjData* d, mjtNum* G, mjtNum* gdot_v) {
  static const char* wheels[3] = {"wheel_1", "wheel_2", "wheel_3"};
  static const char* rotors[3] = {"rotor_1", "rotor_2", "rotor_3"};
  int nid = mj_name2id(m, mjOBJ_NUMERIC, CONSTANTS);
  if (nid < 0 || m->numeric_size[nid] != 4 || m->nv > MAX_DOF) return -1;
  const mjtNum* c = m->numeric_data + m->numeric_adr[nid];
  mjtNum k = c[0], k_over_r = c[0] * c[1], n_gear = c[3];
  int nv = m->nv, rows = n_gear > 0 ? 6 : 3;
  int dx = dof(m, "ball_x"), dy = dof(m, "ball_y"), dw = dof(m, "body");
  int body = mj_name2id(m, mjOBJ_BODY, "body");
  if (dx < 0 || dy < 0 || dw < 0 || body < 0) return -1;

  const mjtNum* R = d->xmat + 9 * body; /* body -> world, row-major */
  const mjtNum* v = d->qvel;
  mjtNum w[3];
  mju_mulMatVec3(w, R, v + dw);
  mju_zero(G, rows * nv);
  for (int i = 0; i < 3; i++) {
    int jid = mj_name2id(m, mjOBJ_JOINT, wheels[i]);
    if (jid < 0) return -1;
    const mjtNum* b = d->xaxis + 3 * jid; /* shaft axis in the world */
    mjtNum a[3], bd[3];
    mju_mulMatTVec3(a, R, b);             /* ... and in body axes */
    mju_cross(bd, w, b);
    mjtNum* g = G + i * nv;
    g[dx] = k_over_r * b[1];
    g[dy] = -k_over_r * b[0];
    for (int j = 0; j < 3; j++) g[dw + j] = -k * a[j];
    g[m->jnt_dofadr[jid]] = 1.0;
    gdot_v[i] = k_over_r * (bd[1] * v[dx] - bd[0] * v[dy]);
    if (rows == 6) {
      int dr = dof(m, rotors[i]);
      if (dr < 0) return -1;
      mjtNum* h = G + (3 + i) * nv;
      h[dr] = 1.0;
      h[m->jnt_dofadr[jid]] = -n_gear;
      gdot_v[3 + i] = 0.0;
    }
  }
  return rows;
}

/* The control callback: qfrc_applied = G^T lambda for this stage. */
void kugle_exact_constraint(const mjModel* m, mjData* d) {
  mjtNum G[MAX_ROWS * MAX_DOF], gdot_v[MAX_ROWS], Y[MAX_ROWS * MAX_DOF];
  mjtNum S[MAX_ROWS * MAX_ROWS], rhs[MAX_ROWS], lambda[MAX_ROWS];
  int rows = kugle_exact_rows(m, d, G, gdot_v);
  if (rows < 0) return;
  int nv = m->nv, nid = mj_name2id(m, mjOBJ_NUMERIC, CONSTANTS);
  mjtNum beta = m->numeric_data[m->numeric_adr[nid] + 2];

  mju_zero(d->qfrc_applied, nv);
  mj_fwdActuation(m, d);
  mj_fwdAcceleration(m, d); /* qacc_smooth: the accelerations without the constraint */
  mj_solveM(m, d, Y, G, rows);
  for (int i = 0; i < rows; i++) {
    const mjtNum* g = G + i * nv;
    rhs[i] = -gdot_v[i] - beta * mju_dot(g, d->qvel, nv) - mju_dot(g, d->qacc_smooth, nv);
    for (int j = 0; j < rows; j++) S[i * rows + j] = mju_dot(g, Y + j * nv, nv);
  }
  mju_cholFactor(S, rows, 0.0);
  mju_cholSolve(lambda, S, rhs, rows);
  for (int i = 0; i < rows; i++) mju_addToScl(d->qfrc_applied, G + i * nv, lambda[i], nv);
}
