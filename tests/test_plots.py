"""cubli_mj.plots: the PNG of a short Cubli run, read back with matplotlib, and its input checks."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from cubli_mj import plots
from cubli_mj.run import settling_time

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DURATION_S = 0.5
TILT_DEG = 10.0


@pytest.fixture(scope="module")
def run(cubli, cubli_params):
    """(panels, t, summary) of a 0.5 s nonlinear-controller run from 10 deg."""
    controller = cubli.make_controller("nonlinear", cubli_params)
    sim = cubli.make_simulation(cubli_params, controller)
    qpos, qvel = cubli.initial_state(cubli_params, TILT_DEG, None)
    sim.set_state(qpos, qvel)
    tr = sim.run(DURATION_S)
    panels = cubli.log_series(cubli_params, tr)
    tilt = panels["tilt [deg]"]["tilt"]
    band = 0.5 * float(tilt.max())
    summary = {"settling_band_deg": band, "settling_time_s": settling_time(tr.t, tilt, band)}
    return panels, tr.t, summary


def test_plot_run_writes_a_png(run, tmp_path):
    panels, t, summary = run
    assert summary["settling_time_s"] is not None  # so the vertical line is drawn too
    path = plots.plot_run(tmp_path, panels, t, "cubli / nonlinear, 10 deg", "plot.png", summary=summary)

    assert path == tmp_path / "plot.png"
    assert path.read_bytes()[:8] == PNG_MAGIC
    image = imread(path)
    height, width = image.shape[:2]
    assert 800 < width < 2000 and height > 150 * len(panels)  # ~150 dpi, a band per panel
    assert len(np.unique(image.reshape(-1, image.shape[-1]), axis=0)) > 1
    assert [p.name for p in tmp_path.iterdir()] == ["plot.png"]  # no temporary file left


def test_plot_run_without_summary_replaces_an_existing_file(run, tmp_path):
    panels, t, _ = run
    (tmp_path / "plot.png").write_bytes(b"old")
    path = plots.plot_run(tmp_path, panels, t, "no summary", "plot.png")
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert [p.name for p in tmp_path.iterdir()] == ["plot.png"]


def test_mismatched_length_names_the_panel_and_line(run, tmp_path):
    panels, t, _ = run
    short = {**panels, "wheel speeds [rad/s]": {**panels["wheel speeds [rad/s]"], "omega_2": t[:-1]}}
    with pytest.raises(ValueError, match=r"'wheel speeds \[rad/s\]'.*'omega_2'"):
        plots.plot_run(tmp_path, short, t, "bad", "plot.png")
    assert list(tmp_path.iterdir()) == []


def test_summary_needs_a_tilt_panel(run, tmp_path):
    panels, t, summary = run
    no_tilt = {k: v for k, v in panels.items() if not k.startswith("tilt")}
    with pytest.raises(ValueError, match="tilt"):
        plots.plot_run(tmp_path, no_tilt, t, "bad", "plot.png", summary=summary)
