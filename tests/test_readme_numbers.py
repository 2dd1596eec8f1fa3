"""The numbers the README quotes from runs are the runs' numbers (issue 13, item 10: the estimator example
quoted 0.056 deg, 2.16 s and 0.069 deg where the code gives 0.038 deg, 2.083 s and 0.080 deg). Each entry
reruns the quoted command through the API and formats its summary as the README prints it."""

import re
from pathlib import Path

import pytest

import cubli_mj

README = Path(__file__).resolve().parents[1] / "README.md"

#: (what, the run, the README's sentence with the summary's keys as format fields)
QUOTES = [
    ("cubli-mj simulate cubli --estimator complementary",
     lambda: cubli_mj.make("cubli", estimator="complementary").run(seed=0),
     "The command above (seed 0): tilt {initial_tilt_deg:.0f}° → {final_tilt_deg:.3f}° in {duration_s:.0f} s, "
     "settling {settling_time_s:.2f} s, tilt estimation error at most {max_tilt_estimation_error_deg:.2f}°, "
     "{final_tilt_estimation_error_deg:.3f}° at the end"),
    ("cubli-mj simulate cubli --set 'structure.com_offset=[0.005,0,0]'",
     lambda: cubli_mj.make("cubli", overrides=["structure.com_offset=[0.005,0,0]"]).run(),
     "the `nonlinear` controller finds the new equilibrium 1.02° from q_u ({final_attitude_error_deg:.2f}° at "
     "{duration_s:.0f} s)"),
]


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


@pytest.mark.parametrize("what, run, sentence", QUOTES, ids=[q[0] for q in QUOTES])
def test_the_readme_quotes_the_run(what, run, sentence):
    expected = sentence.format(**run().summary)
    assert flat(expected) in flat(README.read_text()), f"README: {what} gives {expected!r}"
