"""The numbers the README quotes from runs are the runs' numbers (issue 13, item 10: the estimator example
quoted 0.056 deg, 2.16 s and 0.069 deg where the code gives 0.038 deg, 2.083 s and 0.080 deg). Each entry
reruns the quoted command through the API and formats its summary as the README prints it."""

import functools
import re
from pathlib import Path

import pytest

import cubli_mj

README = Path(__file__).resolve().parents[1] / "README.md"

@functools.lru_cache(maxsize=None)
def fig7() -> dict:
    """pendulum-fig7's measured details, flat."""
    d = cubli_mj.run_experiment("pendulum-fig7")["details"]
    return {**{f"settle_{k}": v for k, v in d["settling_time_s"].items()},
            **{f"tau_{k}": v for k, v in d["peak_abs_torque_Nm"].items()},
            "lqr_vs_exact_1deg_pct": 100 * d["lqr_vs_lqr_exact"]["1 deg"]["angles_over_tilt"]}


#: (what, the run's numbers by name, the README's sentence with those names as format fields)
QUOTES = [
    ("cubli-mj simulate cubli --estimator complementary",
     lambda: cubli_mj.make("cubli", estimator="complementary").run(seed=0).summary,
     "The command above (seed 0): tilt {initial_tilt_deg:.0f}° → {final_tilt_deg:.3f}° in {duration_s:.0f} s, "
     "settling {settling_time_s:.2f} s, tilt estimation error at most {max_tilt_estimation_error_deg:.2f}°, "
     "{final_tilt_estimation_error_deg:.3f}° at the end"),
    ("cubli-mj simulate cubli --set 'structure.com_offset=[0.005,0,0]'",
     lambda: cubli_mj.make("cubli", overrides=["structure.com_offset=[0.005,0,0]"]).run().summary,
     "the `nonlinear` controller finds the new equilibrium 1.02° from q_u ({final_attitude_error_deg:.2f}° at "
     "{duration_s:.0f} s)"),
    ("cubli-mj experiment pendulum-fig7", fig7,
     "Fig. 7: φ, θ, ψ settle in {settle_phi:.2f}, {settle_theta:.2f} and {settle_psi:.2f} s (2 % band) with peak "
     "torques {tau_x:.2f}, {tau_y:.2f}, {tau_z:.2f} N m."),
    ("cubli-mj experiment pendulum-fig7 (lqr against lqr-exact)", fig7,
     "`lqr` and `lqr-exact` agree to {lqr_vs_exact_1deg_pct:.1f} % from 1°"),
]


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


@pytest.mark.parametrize("what, run, sentence", QUOTES, ids=[q[0] for q in QUOTES])
def test_the_readme_quotes_the_run(what, run, sentence):
    expected = sentence.format(**run())
    assert flat(expected) in flat(README.read_text()), f"README: {what} gives {expected!r}"
