"""Cross-check results: each check states what it compares, its measured error, its tolerance and why."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class CheckResult:
    """One row of a cross-check table. ``error`` and ``tolerance`` share ``unit``; ``passed`` is
    ``error <= tolerance`` (NaN never passes)."""

    name: str
    error: float
    tolerance: float
    unit: str
    why: str
    details: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return math.isfinite(self.error) and self.error <= self.tolerance

    def as_dict(self) -> dict:
        return {"name": self.name, "error": self.error, "tolerance": self.tolerance, "unit": self.unit,
                "passed": self.passed, "why": self.why, "details": self.details}


def match_poles(eigenvalues, designed, floor: float | None = None) -> tuple[float, float]:
    """Pair each designed pole with its nearest unused eigenvalue; returns the largest distance (divided by
    max(|designed pole|, floor) when ``floor`` is given) and the largest real part among the eigenvalues left
    over (which must not be unstable)."""
    left = list(eigenvalues)
    worst = 0.0
    for d in designed:
        k = int(np.argmin([abs(e - d) for e in left]))
        gap = abs(left.pop(k) - d)
        worst = max(worst, gap if floor is None else gap / max(abs(d), floor))
    return float(worst), float(max((e.real for e in left), default=-math.inf))


def format_table(results: list[CheckResult]) -> str:
    width = max(len(r.name) for r in results)
    lines = [f"{'check':<{width}}  {'error':>11}  {'tolerance':>11}  unit        result", "-" * (width + 50)]
    for r in results:
        lines.append(f"{r.name:<{width}}  {r.error:11.3e}  {r.tolerance:11.3e}  {r.unit:<10}  "
                     f"{'pass' if r.passed else 'FAIL'}")
    n_fail = sum(not r.passed for r in results)
    lines.append("-" * (width + 50))
    lines.append(f"{len(results) - n_fail}/{len(results)} checks pass")
    lines.append("")
    lines.extend(f"- {r.name}: {r.why}" for r in results)
    return "\n".join(lines)


def sorted_eigenvalues(A):
    """Eigenvalues of ``A`` sorted by real part, descending (then by imaginary part); NaN entries (columns a model
    cannot reach) taken as 0."""
    import numpy as np

    ev = np.linalg.eigvals(np.nan_to_num(np.asarray(A, dtype=float), nan=0.0))
    return ev[np.lexsort((-ev.imag, -ev.real))]
