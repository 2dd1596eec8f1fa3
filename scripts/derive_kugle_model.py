"""Derive the Kugle ballbot's quaternion model (Jespersen's thesis, Ch. 5) from its energies with sympy, and write
it as a plain-Python/numpy module, ``cubli_mj/robots/kugle/model_generated.py``.

    .venv/bin/python scripts/derive_kugle_model.py              # (re)write the committed module
    .venv/bin/python scripts/derive_kugle_model.py --out FILE   # write elsewhere (the staleness test does)
    .venv/bin/python scripts/derive_kugle_model.py --check      # exit 1 if the committed module is stale

The output is deterministic: the same sympy version writes the same file byte for byte (the header names the
version). Nothing here is transcribed from generated code; every expression is built from the thesis's
definitions, cited by equation number.

The derivation
--------------
Generalized coordinates (3.4)/(5.14): chi = [x, y, q0, q1, q2, q3], the ball centre's position in {I} and the
body's attitude quaternion ^K_B q (scalar first, body -> ball/inertial frame), 6 coordinates for 5 degrees of
freedom. The model is parametric: the constants enter as the symbols of ``PARAMETERS`` (the body inertia as a
full symmetric tensor and the centre of mass as a 3-vector, so the "cad" and "measured" options of
models/kugle.toml need no regeneration; the omniwheel map W (4.37)-(4.40) as its nine entries).

Quaternion algebra (App. H): Phi(q) (H.15) and Gamma(q) (H.16), q o p = Phi(q) p = Gamma(p) q.

Energies (§5.2):

* ball (5.15)-(5.18): T_k = 1/2 M_k (xd^2 + yd^2) + 1/2 w_k^T J_k w_k with the rolling constraint
  ^K w_{K'<-K} = (1/r_k) [-yd, xd, 0] (4.6) and J_k = J_k I_3 (5.16); V_k = 0 (5.19);
* body (5.20)-(5.36): T_b = 2 (Phi(q)^T qd)^T J~_b (Phi(q)^T qd) + 1/2 M_b |^I pd_COM|^2 with the augmented
  inertia J~_b = blkdiag(1, J_b) (5.23) and ^B w~ = 2 q* o qd (5.22); the centre of mass
  ^K p~_COM = q o ^B p~_COM o q* = Phi(q) Gamma(q)^T ^B p~_COM (5.25), its velocity by the chain rule (the
  thesis's (5.26)-(5.29)) plus the ball's [xd, yd, 0] (5.30); V_b = M_b g k^T Phi(q) Gamma(q)^T ^B p~_COM (5.36);
* wheels (5.37)-(5.42): T_w = 1/2 J_w |thetad|^2 (5.37)/(5.38), with the inverse kinematics (4.35)/(5.39)
  thetad = W~ Phi(q)^T (Gamma(q) (1/r_k) [0, -yd, xd, 0] - 2 qd), W~ = [0 | W] (4.32); V_w = 0 (5.42).

Euler-Lagrange (5.43)-(5.46) with L = T_k + T_b + T_w - V_b, written M(chi) chidd + c(chi, chid) + G(chi):

* M = d^2 T / d chid^2 (the kinetic energy is a quadratic form in chid);
* c = (d(M chid)/d chi) chid - (dT/d chi)^T, the Coriolis and centrifugal terms C(chi, chid) chid of (5.46),
  generated as a vector (C itself is not unique);
* G = (dV_b / d chi)^T.

Input map (5.52)-(5.57): J_tau = d thetad / d chid, Q(chi) = J_tau^T (a 6 x 3 matrix: generalized force
Q tau_m for the output-shaft torques tau_m). Viscous friction (5.61)-(5.68): D = D_K + D_B + D_M with
D_K = B_vk [xd, yd, 0_4] (5.62), D_B = J_wB^T B_vb ^B w~, J_wB = d ^B w~ / d chid (5.63)-(5.65), and
D_M = J_tau^T B_vm thetad (5.68).

The module gives the unconstrained (5.69) terms; the quaternion constraint (5.70)-(5.90), the projection
H~ (5.79) and the Baumgarte row (5.88), is applied numerically by the hand-written wrapper
``cubli_mj/robots/kugle/analytic.py``. Two symbolic facts it relies on are asserted here: the "1" of J~_b
(5.23) contributes 4 (qd.qd + q.qdd) q to the quaternion rows, which H~ annihilates (Phi(q)^T q = |q|^2 e_0),
and the input map's quaternion block is -2 Phi(q) W~^T (5.56). ``equations_of_motion`` (the one the controllers
evaluate) is written as plain arithmetic on tuples of entries (:data:`ELEMENTWISE`), so that a fleet evaluates it
for all its runs at once on arrays.

Also generated: the thesis's omniwheel map W~ (4.31)-(4.32) from the contact points (4.12) and tangents (4.13)
in alpha, gamma, r_k, r_w, so that a test can hold it against :class:`KuglePlant`'s numbers.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "cubli_mj" / "robots" / "kugle" / "model_generated.py"
COMMAND = "python scripts/derive_kugle_model.py"

#: The functions generated as plain arithmetic on tuples of entries (no numpy), so that the controllers evaluate
#: them on floats in one run and on arrays of states in a fleet (``cubli_mj/elementwise.py``).
ELEMENTWISE = ("equations_of_motion",)

#: The constants, in the order of the generated functions' parameter tuple ``p``.
PARAMETERS = (
    "g", "r_k", "M_k", "J_k", "M_b",
    "p_x", "p_y", "p_z",                                   # ^B p_COM (5.25)
    "J_xx", "J_yy", "J_zz", "J_xy", "J_xz", "J_yz",        # ^B J_b about the centre of mass (5.20)/(5.21)
    "J_w",                                                 # (5.38)
    "W_00", "W_01", "W_02", "W_10", "W_11", "W_12", "W_20", "W_21", "W_22",  # W (4.40), rows = wheels
    "B_vk", "B_vm", "B_vb",                                # (5.62)-(5.68)
)


# --- quaternion algebra (App. H) ------------------------------------------------------------------------------

def Phi(q) -> sp.Matrix:
    """Left-multiplication matrix (H.15): q o p = Phi(q) p."""
    q0, q1, q2, q3 = q
    return sp.Matrix([[q0, -q1, -q2, -q3],
                      [q1, q0, -q3, q2],
                      [q2, q3, q0, -q1],
                      [q3, -q2, q1, q0]])


def Gamma(p) -> sp.Matrix:
    """Right-multiplication matrix (H.16): q o p = Gamma(p) q."""
    p0, p1, p2, p3 = p
    return sp.Matrix([[p0, -p1, -p2, -p3],
                      [p1, p0, p3, -p2],
                      [p2, -p3, p0, p1],
                      [p3, p2, -p1, p0]])


def pure(v) -> sp.Matrix:
    """The "wedge" of App. H: 3-vector -> pure quaternion [0, v]."""
    return sp.Matrix([0, *v])


# --- the derivation -------------------------------------------------------------------------------------------

class Model:
    """All symbols and expressions of the derivation (see the module docstring)."""

    def __init__(self):
        r = dict(real=True)
        self.x, self.y = sp.symbols("x y", **r)
        self.q = sp.Matrix(sp.symbols("q0 q1 q2 q3", **r))
        self.dx, self.dy = sp.symbols("dx dy", **r)
        self.dq = sp.Matrix(sp.symbols("dq0 dq1 dq2 dq3", **r))
        self.chi = sp.Matrix([self.x, self.y, *self.q])                # (5.14)
        self.dchi = sp.Matrix([self.dx, self.dy, *self.dq])
        P = {name: sp.Symbol(name, **r) for name in PARAMETERS}
        self.P = P
        g, r_k, M_k, J_k, M_b, J_w = (P[k] for k in ("g", "r_k", "M_k", "J_k", "M_b", "J_w"))
        q, dq = self.q, self.dq
        Phi_q, Gamma_q = Phi(q), Gamma(q)

        # Ball (5.15)-(5.18): rolling without slip or yaw (4.6).
        w_k = sp.Matrix([-self.dy, self.dx, 0]) / r_k
        self.T_k = (sp.Rational(1, 2) * M_k * (self.dx**2 + self.dy**2)
                    + sp.Rational(1, 2) * (w_k.T * (J_k * sp.eye(3)) * w_k)[0])

        # Body (5.20)-(5.33).
        J_b = sp.Matrix([[P["J_xx"], P["J_xy"], P["J_xz"]],
                         [P["J_xy"], P["J_yy"], P["J_yz"]],
                         [P["J_xz"], P["J_yz"], P["J_zz"]]])
        J_b_tilde = sp.diag(1, J_b)                                      # (5.23)
        w_b = Phi_q.T * dq                                               # 1/2 ^B w~ (5.22)
        T_b_rot = 2 * (w_b.T * J_b_tilde * w_b)[0]                       # (5.24)
        p_B = pure([P["p_x"], P["p_y"], P["p_z"]])
        p_K = (Phi_q * Gamma_q.T * p_B)                                  # ^K p~_COM (5.25)
        dp_K = p_K.jacobian(q) * dq                                      # (5.26)-(5.29)
        v_com = sp.Matrix([self.dx + dp_K[1], self.dy + dp_K[2], dp_K[3]])   # (5.30)
        self.T_b = T_b_rot + sp.Rational(1, 2) * M_b * (v_com.T * v_com)[0]
        self.V_b = M_b * g * p_K[3]                                      # (5.34)-(5.36)
        self.p_com = sp.Matrix([self.x + p_K[1], self.y + p_K[2], p_K[3]])  # ^I p_COM (5.35)

        # Wheels (5.37)-(5.41) with the inverse kinematics (4.35)/(5.39).
        W = sp.Matrix(3, 3, [P[f"W_{i}{j}"] for i in range(3) for j in range(3)])
        W_tilde = sp.zeros(3, 1).row_join(W)                            # [0 | W] (4.32)
        w_rel = Phi_q.T * (Gamma_q * sp.Matrix([0, -self.dy, self.dx, 0]) / r_k - 2 * dq)  # ^B w~_{K'<-B}
        self.w_rel = w_rel
        self.thetad = W_tilde * w_rel                                    # (4.35)
        self.T_w = sp.Rational(1, 2) * J_w * (self.thetad.T * self.thetad)[0]  # (5.37)/(5.38)

        self.T = self.T_k + self.T_b + self.T_w                          # (5.43)
        self.V = self.V_b

        # Euler-Lagrange (5.44)-(5.46): M chidd + c + G = 0.
        dT = sp.Matrix([self.T]).jacobian(self.dchi).T                   # (dT/dchid)^T
        self.M = dT.jacobian(self.dchi)
        self.c = dT.jacobian(self.chi) * self.dchi - sp.Matrix([self.T]).jacobian(self.chi).T
        self.G = sp.Matrix([self.V]).jacobian(self.chi).T

        # Input map (5.52)-(5.57).
        self.J_tau = self.thetad.jacobian(self.dchi)
        self.Q = self.J_tau.T

        # Friction (5.61)-(5.68).
        w_body = 2 * Phi_q.T * dq                                        # ^B w~_{B<-K} (5.63)
        J_wB = w_body.jacobian(self.dchi)                                # (5.64)
        D_K = P["B_vk"] * sp.Matrix([self.dx, self.dy, 0, 0, 0, 0])      # (5.62)
        D_B = J_wB.T * P["B_vb"] * w_body                                # (5.65)
        D_M = self.J_tau.T * P["B_vm"] * self.thetad                     # (5.68)
        self.D = D_K + D_B + D_M

        self.W_tilde_sym = W_tilde
        self._check()

    def _check(self):
        """Symbolic facts the wrapper relies on (see the module docstring)."""
        q, dq = self.q, self.dq
        Phi_q = Phi(q)
        # Quaternion block of J_tau^T (5.56): -2 Phi(q) W~^T.
        _require(sp.expand(self.Q[2:, :] - (-2 * Phi_q * self.W_tilde_sym.T)) == sp.zeros(4, 3),
                 "the quaternion block of J_tau^T is not -2 Phi(q) W~^T (5.56)")
        # The "1" of J~_b (5.23) adds 2 (q.qd)^2 to T; its Euler-Lagrange term is 4 (qd.qd + q.qdd) q, which the
        # projection [0 I_3] Phi(q)^T of (5.79) removes.
        s = (q.T * dq)[0]
        extra = sp.Matrix([2 * s**2])
        ddq = sp.Matrix(sp.symbols("ddq0:4", real=True))
        d_dq = extra.jacobian(dq).T
        el = d_dq.jacobian(q) * dq + d_dq.jacobian(dq) * ddq - extra.jacobian(q).T
        _require(sp.expand(el - 4 * ((dq.T * dq)[0] + (q.T * ddq)[0]) * q) == sp.zeros(4, 1),
                 "the Euler-Lagrange term of the 1 in J~_b (5.23) is not 4 (qd.qd + q.qdd) q")
        _require(sp.expand((Phi_q.T * q)[1:, :]) == sp.zeros(3, 1), "H~ (5.79) does not annihilate q")


def _require(ok: bool, what: str):
    if not ok:
        raise RuntimeError(f"derivation check failed: {what}")


def omniwheel_W_tilde():
    """W~ (4.31)-(4.32) from the contact points (4.12) and the tangents (4.13): row i is
    -(1/r_w) [-d_m,i . p_c,i, (d_m,i x p_c,i)^T]."""
    r = dict(real=True)
    r_k, r_w, alpha, gamma = sp.symbols("r_k r_w alpha gamma", **r)
    rows = []
    for i in range(3):
        p_c = r_k * sp.Matrix([sp.cos(gamma * i) * sp.sin(alpha), sp.sin(gamma * i) * sp.sin(alpha), sp.cos(alpha)])
        d_m = sp.Matrix([-sp.sin(gamma * i), sp.cos(gamma * i), 0])
        rows.append((-(1 / r_w) * sp.Matrix([[-(d_m.T * p_c)[0], *d_m.cross(p_c)]])).applyfunc(sp.simplify))
    return (r_k, r_w, alpha, gamma), sp.Matrix.vstack(*rows)


# --- code generation ------------------------------------------------------------------------------------------

class _Printer(PythonCodePrinter):
    """Plain-float Python: small integer powers as products (faster than ** on floats), math.sin/cos."""

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.as_base_exp()
        if exp.is_Integer and 2 <= int(exp) <= 4:
            b = self.parenthesize(base, 100)  # atoms and cse temporaries only, after cse
            return "(" + "*".join([b] * int(exp)) + ")"
        if exp.is_Integer and int(exp) == -1:
            return f"(1.0/{self.parenthesize(base, 100)})"
        return super()._print_Pow(expr, rational=rational)


_PRINTER = _Printer({"standard": "python3", "fully_qualified_modules": True})


def _code(expr) -> str:
    return _PRINTER.doprint(expr)


def _function(name: str, args: list[tuple[str, list]], doc: str, outputs: list[tuple[str, object]],
              returns: str, elementwise: bool = False) -> str:
    """Straight-line code: unpack the arguments, the cse temporaries, then the outputs.

    ``args``: (argument name, list of symbols to unpack from it, or None for a scalar argument named as its
    symbol). ``outputs``: (kind, expr) with kind "scalar",
    "vector" (sympy column), "matrix" or "symmetric" (only the upper triangle is computed). With
    ``elementwise`` the vectors and matrices are (nested) tuples of their entries instead of numpy arrays, so
    that the function is plain arithmetic throughout and runs on floats or on arrays of states alike
    (``cubli_mj/elementwise.py``).
    """
    flat = []
    for kind, e in outputs:
        if kind == "scalar":
            flat.append(e)
        elif kind == "vector":
            flat.extend(list(e))
        elif kind == "matrix":
            flat.extend(list(e))
        elif kind == "symmetric":
            n = e.shape[0]
            flat.extend(e[i, j] for i in range(n) for j in range(i, n))
        else:
            raise ValueError(kind)
    temps, reduced = sp.cse(flat, symbols=sp.numbered_symbols("t"), order="canonical")

    used = set().union(*(sp.sympify(e).free_symbols for _, e in temps)) if temps else set()
    used |= set().union(*(sp.sympify(e).free_symbols for e in reduced)) if reduced else set()
    lines = [f"def {name}({', '.join(a for a, _ in args)}):", f'    """{doc}"""']
    for arg, syms in args:
        if syms is None:  # a scalar argument named as its symbol
            continue
        names = [str(s) if s in used else "_" for s in syms]
        if all(n == "_" for n in names):
            continue
        lines.append(f"    {', '.join(names)}, = {arg}" if len(names) == 1 else f"    {', '.join(names)} = {arg}")
    for t, e in temps:
        lines.append(f"    {t} = {_code(e)}")
    k = 0
    for idx, (kind, e) in enumerate(outputs):
        var = f"out{idx}"
        if kind == "scalar":
            lines.append(f"    {var} = {_code(reduced[k])}")
            k += 1
        elif kind == "vector":
            n = e.shape[0]
            entries = ", ".join(_code(v) for v in reduced[k:k + n])
            lines.append(f"    {var} = ({entries})" if elementwise else f"    {var} = np.array([{entries}])")
            k += n
        elif kind == "matrix":
            n, m = e.shape
            opening, closing = ("(", ")") if elementwise else ("[", "]")
            rows = []
            for i in range(n):
                rows.append(opening + ", ".join(_code(v) for v in reduced[k + i * m:k + (i + 1) * m]) + closing)
            outer = ("(", ")") if elementwise else ("np.array([", "])")
            lines.append(f"    {var} = {outer[0]}\n        " + ",\n        ".join(rows) + outer[1])
            k += n * m
        elif elementwise:  # symmetric: the upper triangle's entries, then the rows naming them
            n = e.shape[0]
            for i in range(n):
                for j in range(i, n):
                    lines.append(f"    {var}_{i}{j} = {_code(reduced[k])}")
                    k += 1
            rows = ["(" + ", ".join(f"{var}_{min(i, j)}{max(i, j)}" for j in range(n)) + ")" for i in range(n)]
            lines.append(f"    {var} = (\n        " + ",\n        ".join(rows) + ")")
        else:  # symmetric
            n = e.shape[0]
            lines.append(f"    {var} = np.empty(({n}, {n}))")
            for i in range(n):
                for j in range(i, n):
                    v = _code(reduced[k])
                    k += 1
                    if i == j:
                        lines.append(f"    {var}[{i}, {j}] = {v}")
                    else:
                        lines.append(f"    {var}[{i}, {j}] = {var}[{j}, {i}] = {v}")
    lines.append(f"    return {returns}")
    return "\n".join(lines) + "\n"


HEADER = '''\
# GENERATED FILE - DO NOT EDIT. Written by `{command}` (sympy {sympy}) from the energies of Jespersen's
# Kugle thesis, Ch. 5; regenerate with that command after changing the derivation, and commit both.
"""The Kugle ballbot's unconstrained equations of motion (5.69), generated symbolically.

    M(chi) chidd + c(chi, chid) + G(chi) + D(chi, chid) = Q(chi) tau_m

chi = [x, y, q0, q1, q2, q3] (5.14): the ball centre in {{I}} and the body quaternion ^K_B q (scalar first).
M = d^2 T / d chid^2, c = C(chi, chid) chid (Coriolis and centrifugal), G = dV/dchi, D the viscous friction
(5.61)-(5.68), Q = J_tau^T (5.56)/(5.57). The quaternion's unit-norm constraint is not applied here: see
``cubli_mj/robots/kugle/analytic.py`` (projection (5.79), regularized row (5.88)). The derivation and every
equation number: ``scripts/derive_kugle_model.py``.

Every function takes the constants as one tuple ``p`` in the order of ``PARAMETERS`` (SI units; the body inertia
J_b about the centre of mass, the centre of mass ^B p_COM, the omniwheel map W of (4.40) with theta_dot = W
^B omega_{{K'<-B}}). ``equations_of_motion`` returns tuples of entries computed with + - * / only, so that it runs
on floats and on arrays of states alike; the others return numpy arrays.
"""

import math

import numpy as np

PARAMETERS = {parameters}
'''


def generate() -> str:
    m = Model()
    chi_args = ("chi", list(m.chi))
    dchi_args = ("dchi", list(m.dchi))
    p_args = ("p", [m.P[k] for k in PARAMETERS])

    parts = [HEADER.format(command=COMMAND, sympy=sp.__version__,
                           parameters="(\n    " + "\n    ".join(
                               ", ".join(repr(n) for n in PARAMETERS[i:i + 8]) + ","
                               for i in range(0, len(PARAMETERS), 8)) + "\n)")]
    funcs = [
        ("mass_matrix", [chi_args, p_args], "M(chi) = d^2 T / d chid^2, 6 x 6 (unconstrained, (5.46)).",
         [("symmetric", m.M)], "out0"),
        ("coriolis", [chi_args, dchi_args, p_args], "c = C(chi, chid) chid = d(M chid)/dchi chid - (dT/dchi)^T (5.46).",
         [("vector", m.c)], "out0"),
        ("gravity", [chi_args, p_args], "G(chi) = (dV_b/dchi)^T, V_b of (5.36).",
         [("vector", m.G)], "out0"),
        ("friction", [chi_args, dchi_args, p_args], "D = D_K + D_B + D_M (5.61)-(5.68).",
         [("vector", m.D)], "out0"),
        ("input_matrix", [chi_args, p_args], "Q(chi) = J_tau^T (5.56)/(5.57), 6 x 3: generalized force Q tau_m.",
         [("matrix", m.Q)], "out0"),
        ("equations_of_motion", [chi_args, dchi_args, p_args],
         "(M, h, Q) with h = c + G + D: M chidd + h = Q tau_m (5.69), in one pass, as nested tuples of\n"
         "    entries (rows of M and Q). Elementwise: each argument entry may be a float or an array of states.",
         [("symmetric", m.M), ("vector", m.c + m.G + m.D), ("matrix", m.Q)], "out0, out1, out2"),
        ("kinetic_energy", [chi_args, dchi_args, p_args], "T = T_k + T_b + T_w (5.18), (5.24), (5.37).",
         [("scalar", m.T)], "out0"),
        ("potential_energy", [chi_args, p_args], "V = V_b (5.36) (V_k = V_w = 0).",
         [("scalar", m.V)], "out0"),
        ("wheel_rates", [chi_args, dchi_args, p_args], "theta_dot (4.35)/(5.39), the wheels relative to the body.",
         [("vector", m.thetad)], "out0"),
        ("com_position", [chi_args, p_args], "^I p_COM (5.35), the body's centre of mass in {I}.",
         [("vector", m.p_com)], "out0"),
    ]
    for name, args, doc, outputs, returns in funcs:
        parts.append("\n\n" + _function(name, args, doc, outputs, returns, elementwise=name in ELEMENTWISE))

    syms, Wt = omniwheel_W_tilde()
    parts.append("\n\n" + _function(
        "omniwheel_W_tilde", [(str(s), None) for s in syms],
        "W~ (4.31)-(4.32), 3 x 4, from the contact points (4.12) and tangents (4.13) (not (4.34) as printed).",
        [("matrix", Wt)], "out0"))
    return "".join(parts)


def write_or_check(generate_text, out_default: Path, command: str, description: str, argv=None) -> int:
    """The command line of a model-generating script: write the generated module (``--out`` elsewhere), or with
    ``--check`` exit 1 if the file differs from what would be written."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", type=Path, default=out_default,
                    help=f"output file (default {out_default.relative_to(ROOT)})")
    ap.add_argument("--check", action="store_true", help="do not write; exit 1 if the output file differs")
    args = ap.parse_args(argv)
    text = generate_text()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.exists() else None
        if current != text:
            print(f"{args.out}: stale; regenerate with `{command}`", file=sys.stderr)
            return 1
        print(f"{args.out}: up to date")
        return 0
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    return write_or_check(generate, DEFAULT_OUT, COMMAND, __doc__.splitlines()[0], argv)


if __name__ == "__main__":
    sys.exit(main())
