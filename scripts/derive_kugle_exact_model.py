"""Derive the Kugle ballbot's equations of motion with the omniwheel constraint treated as what it is, a
nonholonomic constraint (Lagrange-d'Alembert), and with the exact wheel energy (the cross term), and write them as
``cubli_mj/robots/kugle/model_exact_generated.py``.

    .venv/bin/python scripts/derive_kugle_exact_model.py              # (re)write the committed module
    .venv/bin/python scripts/derive_kugle_exact_model.py --out FILE   # write elsewhere (the staleness test does)
    .venv/bin/python scripts/derive_kugle_exact_model.py --check      # exit 1 if the committed module is stale

The energies, the coordinates and the code generator are those of ``scripts/derive_kugle_model.py`` (imported, not
copied), so the two models share every term that the correction does not touch. The output is deterministic for
a given sympy version.

What is corrected
-----------------
Jespersen's Ch. 5 substitutes the wheel rates thetad = J(chi) chid ((4.35)/(5.39)) into the Lagrangian (5.43)
and then applies Euler-Lagrange (5.44)-(5.46) to a function of (chi, chid) only. That is right for a holonomic
constraint and wrong for this one: thetad_i = (r_k/r_w) a_i . w_rel is a component of the body's angular velocity
relative to the ball along a body-fixed axis, which is not the time derivative of any function of the attitudes.
Second, (5.37) keeps only the wheels' spin relative to the body, 1/2 J_w |thetad|^2, with their locked inertia in
J_b; a spinning element e on shaft i (inertia J_e about a_i, rate r_e thetad_i relative to the body) has the
energy 1/2 J_e (r_e thetad_i + a_i . w_B)^2, which is the locked part, the relative part and the cross term

    T_cross = J_c thetad^T C w_B,   J_c = sum_e J_e r_e,   C = [a_0; a_1; a_2] = -(r_w/r_k) W  (4.40),

with w_B = 2 [0 I_3] Phi(q)^T qd the body's angular velocity ((5.22), (H.51)). J_c is a parameter: J_w for the
lumped wheel (one element at ratio 1, (D.9)'s J_w), J_ow + n (J_m + J_g) for the drivetrain (omniwheel at ratio 1,
rotor and gear at n); J_c = 0 is the thesis's energy. The relative energy 1/2 J_w |thetad|^2 is the same in all
three because J_w = J_ow + n^2 (J_m + J_g) (D.9).

The derivation
--------------
Coordinates: chi = [x, y, q0..q3] (5.14) and the wheel angles theta (3), relative to the body. T and V do not
depend on theta (cyclic). The ball's rolling constraint (4.6) is substituted into T_k (5.15)-(5.18) as the thesis
does; that is exact, because its map from [xd, yd] to the ball's world-frame angular velocity is constant and the
ball's inertia is isotropic, so the ball's inertial force J_k d/dt(w_K) has no velocity term.

1. The Lagrangian with thetad as an independent velocity::

       L(chi, chid, thetad) = T_k + T_b + 1/2 J_w thetad^T thetad + J_c thetad^T C w_B(chi, chid) - V_b

   with T_k (5.18), T_b (5.24)/(5.30), V_b (5.36) exactly as in the thesis.
2. Lagrange-d'Alembert: the integral of (dL + virtual work) vanishes for the virtual displacements that satisfy
   the constraint, delta theta = J(chi) delta chi, J = d thetad / d chid = J_tau (5.52)-(5.55). Writing
   E_chi = d/dt dL/dchid - dL/dchi and E_theta = d/dt dL/dthetad (dL/dtheta = 0), with every d/dt a total
   derivative in which thetad and its rate are still free symbols::

       E_chi + J^T E_theta + G + D = J^T tau   (+ the quaternion multiplier (5.73)/(5.74))

   The motor torque tau_i acts between the body and wheel i; theta_i being relative, its virtual work is
   tau . delta theta = (J^T tau) . delta chi: the thesis's input map Q = J_tau^T (5.56)/(5.57), unchanged. The
   viscous terms D (5.61)-(5.68) are the thesis's.
3. Eliminate the wheels with the constraint: thetad = J chid, thetaddot = J chidd + (d(J chid)/dchi) chid. The
   result is M chidd + h = Q tau (the form of (5.69)) with

       M = d^2 T_c / d chid^2,   T_c(chi, chid) = T(chi, chid, J chid),

   i.e. the mass matrix of the substituted energy (for J_c = 0 the thesis's M), and h = c + G + D.
4. The thesis's error: Euler-Lagrange of L_c(chi, chid) = L(chi, chid, J chid), by the chain rule, is the
   Lagrange-d'Alembert left side plus

       S = [dJ/dt^T - (d(J chid)/dchi)^T] p,     p = dL/dthetad at thetad = J chid = J_w thetad + J_c C w_B,

   componentwise S_j = sum_k sum_l p_k (dJ_kj/dchi_l - dJ_kl/dchi_j) chid_l: the curl of the constraint's rows
   (zero iff the constraint were integrable) against the wheels' momentum. S is quadratic in the velocities,
   vanishes at rest, and chid . S = 0 (antisymmetric in j, l), so it does no work: both models conserve T + V,
   and they share the linearization at rest. ``substitution_force`` is S (with the given J_c); for J_c = 0 the
   thesis's generated h (``model_generated.py``) is this module's h plus S.
5. The quaternion's unit norm is then handled exactly as the thesis does (5.70)-(5.90), by the wrapper
   ``cubli_mj/robots/kugle/exact_analytic.py``: the projection H~ (5.79) and the row q . qdd = -qd . qd (5.88).
   As in the thesis, the energies are written for any quaternion (off the unit sphere the formulas are only an
   extension, which the projection makes immaterial).

For J_c = 0 the wheel term is J^T J_w thetaddot = J_w (r_k/r_w)^2 C^T C d/dt(w_rel) in the rows of the body's
rotation relative to the ball: a constant inertia without velocity terms on that rotation, which is what the
MuJoCo ``thesis`` model's armature on its body-ball joint is.

Checked here as exact polynomial identities (any point, on the unit sphere or not): the mass matrix read off the
elimination equals the Hessian of T_c; Euler-Lagrange of T_c equals this model plus S; chid . S = 0; and
chid . c = 1/2 chid^T Mdot chid (so T_c + V is conserved without input and friction). And at a seeded rational
point, for J_c = 0, M equals the thesis's and the thesis's M chidd + c equals this model's plus S.
``tests/test_kugle_exact_analytic.py`` holds the generated code against KugleAnalytic and the MuJoCo ``thesis``
model; ``cubli-mj crosscheck kugle`` against the ``exact`` MuJoCo model and a Newton-Euler model, and
``cubli-mj experiment kugle-exact-vs-thesis`` measures how far it is from the thesis's.
"""

from __future__ import annotations

import importlib.util
import random
import sys
from pathlib import Path

import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "cubli_mj" / "robots" / "kugle" / "model_exact_generated.py"
COMMAND = "python scripts/derive_kugle_exact_model.py"


def _load_base():
    """scripts/derive_kugle_model.py as a module (the thesis's energies and the code generator)."""
    path = Path(__file__).resolve().with_name("derive_kugle_model.py")
    spec = importlib.util.spec_from_file_location("derive_kugle_model", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


base = _load_base()

#: The functions generated as plain arithmetic on tuples of entries (floats or arrays of states alike).
ELEMENTWISE = ("equations_of_motion",)

#: The constants: the thesis's, then the cross-term coefficient J_c = sum_e J_e r_e and the wheel radius r_w
#: (C = -(r_w/r_k) W).
PARAMETERS = base.PARAMETERS + ("J_c", "r_w")


class ExactModel:
    """The Lagrange-d'Alembert derivation of the module docstring, on top of the thesis's energies (the ``Model`` of
    ``derive_kugle_model.py``). The calculus is done on expanded polynomials with rational coefficients (a sparse
    sympy ``ring`` in the constants, 1/r_k as its own generator, and the coordinates, velocities and
    accelerations), which is fast and makes the identities of ``_check`` exact symbolic comparisons."""

    def __init__(self):
        m = base.Model()
        self.base = m
        r = dict(real=True)
        self.chi, self.dchi = m.chi, m.dchi
        self.ddchi = sp.Matrix(sp.symbols("ddx ddy ddq0 ddq1 ddq2 ddq3", **r))
        self.thd = sp.Matrix(sp.symbols("thd0 thd1 thd2", **r))      # the wheel rates, free velocities
        self.thdd = sp.Matrix(sp.symbols("thdd0 thdd1 thdd2", **r))
        P = dict(m.P)
        P["J_c"], P["r_w"] = sp.Symbol("J_c", **r), sp.Symbol("r_w", **r)
        self.P = P
        self.inv_r_k = inv_r_k = sp.Symbol("inv_r_k", positive=True)
        constants = [P[k] for k in PARAMETERS if k != "r_k"] + [inv_r_k]
        variables = [*self.chi, *self.dchi, *self.ddchi, *self.thd, *self.thdd]
        R, *gens = sp.ring(constants + variables, sp.QQ)
        self.ring = R
        ring_of = dict(zip(constants + variables, gens))
        chi, dchi, ddchi, thd, thdd = (
            [ring_of[v] for v in vec] for vec in (self.chi, self.dchi, self.ddchi, self.thd, self.thdd))
        self._ring_vars = dict(chi=chi, dchi=dchi, ddchi=ddchi)
        to_inverse = {P["r_k"]: 1 / inv_r_k}

        def poly(e):  # an expression of the thesis's derivation as a ring element
            return R.from_expr(sp.expand(sp.expand(e).xreplace(to_inverse)))

        q, dq = m.q, m.dq
        W = sp.Matrix(3, 3, [P[f"W_{i}{j}"] for i in range(3) for j in range(3)])
        C = -(P["r_w"] / P["r_k"]) * W                                   # rows a_i, from (4.40)
        w_B = 2 * (base.Phi(q).T * dq)[1:, :]                            # ^B w_B (5.22)/(H.51)

        # 1. The Lagrangian with thetad free (module docstring): T_k (5.18) + T_b (5.24)/(5.30) + wheels.
        T_w = sp.Rational(1, 2) * P["J_w"] * (self.thd.T * self.thd)[0]  # (5.37)/(5.38)
        T_cross = P["J_c"] * (self.thd.T * C * w_B)[0]                   # sum_i J_c thetad_i (a_i . w_B)
        T = poly(m.T_k + m.T_b) + poly(T_w + T_cross)
        V = poly(m.V)

        def ddt(f):  # total time derivative, thetad and its rate free
            out = R.zero
            for a, da in zip(chi + dchi + thd, dchi + ddchi + thdd):
                out += f.diff(a) * da
            return out

        # 2. Lagrange-d'Alembert: E_chi + J^T E_theta + G + D = J^T tau.
        thetad = [poly(e) for e in m.thetad]                             # (4.35)/(5.39)
        J = [[f.diff(v) for v in dchi] for f in thetad]                  # J_tau (5.52)-(5.55)
        E_chi = [ddt(T.diff(v)) - T.diff(a) for a, v in zip(chi, dchi)]
        E_th = [ddt(T.diff(v)) for v in thd]
        lhs = [E_chi[j] + sum((J[i][j] * E_th[i] for i in range(3)), R.zero) for j in range(6)]

        # 3. Eliminate thetad and its rate with the constraint: thetad = J chid, thetaddot = J chidd + dJ/dt chid.
        thetadd = [sum((J[i][k] * ddchi[k] + thetad[i].diff(chi[k]) * dchi[k] for k in range(6)), R.zero)
                   for i in range(3)]
        on_constraint = dict(zip(thd + thdd, thetad + thetadd))

        def constrained(f):  # thdd's replacement holds no thd: one simultaneous pass is right
            return _substitute(f, on_constraint)

        lhs = [constrained(f) for f in lhs]
        M_elim = [[f.diff(a) for a in ddchi] for f in lhs]
        c = [f - sum((M_elim[j][k] * ddchi[k] for k in range(6)), R.zero) for j, f in enumerate(lhs)]
        T_c = constrained(T)                                             # the energy on the constraint
        M = [[T_c.diff(a).diff(b) for b in dchi] for a in dchi]          # symmetric by construction
        p_theta = [constrained(T.diff(v)) for v in thd]                  # J_w thetad + J_c C w_B

        # 4. The substitution force of Euler-Lagrange on T_c.
        S = [sum(((sum((J[i][j].diff(chi[k]) * dchi[k] for k in range(6)), R.zero) - thetad[i].diff(chi[j]))
                  * p_theta[i] for i in range(3)), R.zero) for j in range(6)]

        self._polys = dict(T_c=T_c, M=M, M_elim=M_elim, c=c, S=S)
        symbols = [*constants[:-1], 1 / P["r_k"], *variables]
        n_const = len(constants)

        def expr(f):  # back to an expression, the terms gathered by their monomials in the variables
            groups: dict = {}
            for monom, coeff in f.terms():
                groups.setdefault(monom[n_const:], []).append((monom[:n_const], coeff))
            out = []
            for var_monom in sorted(groups):
                coeff = sp.Add(*(sp.Rational(cf.numerator, cf.denominator) * _monomial(symbols, cm)
                                 for cm, cf in groups[var_monom]))
                out.append(coeff * _monomial(symbols[n_const:], var_monom))
            return sp.Add(*out)

        self.M = sp.Matrix(6, 6, [expr(f) for row in M for f in row])
        self.c = sp.Matrix([expr(f) for f in c])
        self.S = sp.Matrix([expr(f) for f in S])
        # T_c printed as its parts, T with thetad replaced by (4.35) (shorter code than the expanded T_c)
        self.T_structured = (T_w + T_cross).xreplace(dict(zip(self.thd, m.thetad))) + m.T_k + m.T_b
        self.V = expr(V)
        self.thetad = sp.Matrix([expr(f) for f in thetad])
        self.p_theta = sp.Matrix([expr(f) for f in p_theta])
        self.G, self.D, self.Q = m.G, m.D, m.Q                           # (5.36), (5.61)-(5.68), (5.56)/(5.57)
        self._check()

    def _check(self):
        """The identities of the module docstring, as exact polynomial identities, and the comparison with the
        thesis's own expressions at a seeded rational point."""
        p, R = self._polys, self.ring
        chi, dchi, ddchi = (self._ring_vars[k] for k in ("chi", "dchi", "ddchi"))
        M, T_c, c, S = p["M"], p["T_c"], p["c"], p["S"]
        _require(M == p["M_elim"], "the eliminated equations' mass matrix is not the Hessian of T_c")
        Ma = [sum((M[j][k] * ddchi[k] for k in range(6)), R.zero) for j in range(6)]
        el = []
        for v, a0 in zip(dchi, chi):                                     # Euler-Lagrange of T_c (5.44)-(5.46)
            dT = T_c.diff(v)
            el.append(sum((dT.diff(a) * da + dT.diff(w) * dw for a, da, w, dw in zip(chi, dchi, dchi, ddchi)),
                          R.zero) - T_c.diff(a0))
        _require(all(el[j] == Ma[j] + c[j] + S[j] for j in range(6)),
                 "Euler-Lagrange of T_c is not the Lagrange-d'Alembert equations plus S")
        _require(sum((dchi[j] * S[j] for j in range(6)), R.zero) == 0, "the substitution force does work")
        Mdot_v = [sum((M[i][j].diff(a) * da * dchi[j] for a, da in zip(chi, dchi) for j in range(6)), R.zero)
                  for i in range(6)]
        power = sum((dchi[j] * (2 * c[j] - Mdot_v[j]) for j in range(6)), R.zero)
        _require(power == 0, "chid . c != 1/2 chid^T Mdot chid: the model would not conserve energy")
        # J_c = 0 against the thesis's own expressions (derive_kugle_model.Model), at a rational point
        rng = random.Random(12)
        point = {s: sp.Rational(rng.randint(-40, 40), rng.randint(7, 23))
                 for s in [*self.chi, *self.dchi, *self.ddchi, *(self.P[k] for k in PARAMETERS)]}
        point[self.P["r_k"]] = sp.Rational(rng.randint(1, 30), rng.randint(7, 23))
        point[self.P["J_c"]] = sp.Integer(0)
        a = sp.Matrix([point[s] for s in self.ddchi])
        M_th, c_th = self.base.M.xreplace(point), self.base.c.xreplace(point)
        M_x = self.M.xreplace(point)
        _require(M_x == M_th, "with J_c = 0 the mass matrix is not the thesis's (5.46)")
        _require(M_th * a + c_th == M_x * a + self.c.xreplace(point) + self.S.xreplace(point),
                 "with J_c = 0 the thesis's M chidd + c is not this model's plus S")


def _monomial(symbols, exponents):
    return sp.Mul(*(s**e for s, e in zip(symbols, exponents) if e))


def _substitute(f, subs: dict):
    """The ring element f with the generators that are keys of ``subs`` replaced by their values (elements of the
    same ring), all at once: the terms grouped by their powers of the replaced generators."""
    R = f.ring
    idx = [R.gens.index(x) for x in subs]
    values = list(subs.values())
    groups: dict = {}
    for monom, coeff in f.terms():
        key = tuple(monom[i] for i in idx)
        rest = list(monom)
        for i in idx:
            rest[i] = 0
        groups.setdefault(key, []).append((tuple(rest), coeff))
    powers: dict = {}
    out = R.zero
    for key in sorted(groups):
        term = R.from_terms(groups[key])
        for k, e in enumerate(key):
            if e:
                if (k, e) not in powers:
                    powers[(k, e)] = values[k] ** e
                term = term * powers[(k, e)]
        out += term
    return out


def _require(ok: bool, what: str):
    if not ok:
        raise RuntimeError(f"derivation check failed: {what}")


HEADER = '''\
# GENERATED FILE - DO NOT EDIT. Written by `{command}` (sympy {sympy}): the Kugle's equations of motion by
# Lagrange-d'Alembert with the exact wheel energy; regenerate with that command after changing the derivation.
# ruff: noqa
"""The Kugle ballbot's unconstrained equations of motion, the omniwheel constraint treated as nonholonomic.

    M(chi) chidd + c(chi, chid) + G(chi) + D(chi, chid) = Q(chi) tau_m

in the thesis's coordinates chi = [x, y, q0, q1, q2, q3] (5.14) and with its G, D and Q = J_tau^T; M and c come
from Lagrange-d'Alembert with the wheel rates kept as velocities and the cross term J_c thetad^T C w_B of the
exact wheel energy (J_c = 0: the thesis's energy). The derivation: ``scripts/derive_kugle_exact_model.py``. The
quaternion's unit norm is applied by ``cubli_mj/robots/kugle/exact_analytic.py`` ((5.70)-(5.90)).

Every function takes the constants as one tuple ``p`` in the order of ``PARAMETERS``: those of
``model_generated.PARAMETERS`` and then J_c (sum_e J_e r_e, kg m^2) and r_w (m). ``equations_of_motion`` returns
tuples of entries computed with + - * / only (floats or arrays of states alike); the others return numpy arrays.
"""

import numpy as np

PARAMETERS = {parameters}
'''


def generate() -> str:
    m = ExactModel()
    chi_args = ("chi", list(m.chi))
    dchi_args = ("dchi", list(m.dchi))
    p_args = ("p", [m.P[k] for k in PARAMETERS])
    parameters = "(\n    " + "\n    ".join(", ".join(repr(n) for n in PARAMETERS[i:i + 8]) + ","
                                           for i in range(0, len(PARAMETERS), 8)) + "\n)"
    parts = [HEADER.format(command=COMMAND, sympy=sp.__version__, parameters=parameters)]
    funcs = [
        ("gravity", [chi_args, p_args], "G(chi) = (dV_b/dchi)^T, V_b of (5.36).", [("vector", m.G)], "out0"),
        ("friction", [chi_args, dchi_args, p_args], "D = D_K + D_B + D_M (5.61)-(5.68).",
         [("vector", m.D)], "out0"),
        ("input_matrix", [chi_args, p_args], "Q(chi) = J_tau^T (5.56)/(5.57), 6 x 3.",
         [("matrix", m.Q)], "out0"),
        ("equations_of_motion", [chi_args, dchi_args, p_args],
         "(M, h, Q) with h = c + G + D: M chidd + h = Q tau_m, as nested tuples of entries (rows of M and Q).\n"
         "    M = d^2 T_c / d chid^2 (T_c the energy with thetad = J chid), c the Lagrange-d'Alembert velocity\n"
         "    terms. Elementwise: each argument entry may be a float or an array of states (M at chid = 0 is M).",
         [("symmetric", m.M), ("vector", m.c + m.G + m.D), ("matrix", m.Q)], "out0, out1, out2"),
        ("substitution_force", [chi_args, dchi_args, p_args],
         "S = [dJ/dt^T - (d(J chid)/dchi)^T] p: what Euler-Lagrange on the substituted energy adds (workless).",
         [("vector", m.S)], "out0"),
        ("kinetic_energy", [chi_args, dchi_args, p_args],
         "T_c = T_k + T_b + 1/2 J_w |thetad|^2 + J_c thetad^T C w_B, thetad = J chid.",
         [("scalar", m.T_structured)], "out0"),
        ("potential_energy", [chi_args, p_args], "V = V_b (5.36).", [("scalar", m.V)], "out0"),
        ("wheel_rates", [chi_args, dchi_args, p_args], "theta_dot (4.35)/(5.39), the wheels relative to the body.",
         [("vector", m.thetad)], "out0"),
        ("wheel_momentum", [chi_args, dchi_args, p_args],
         "p = dL/dthetad = J_w thetad + J_c C w_B, the wheels' spin momenta about their shafts.",
         [("vector", m.p_theta)], "out0"),
    ]
    for name, args, doc, outputs, returns in funcs:
        parts.append("\n\n" + base._function(name, args, doc, outputs, returns, elementwise=name in ELEMENTWISE))
    return "".join(parts)


def main(argv=None) -> int:
    return base.write_or_check(generate, DEFAULT_OUT, COMMAND, __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
