"""A finished run as a PNG: stacked time-series panels over a shared time axis, as in Bobrow's figures.

Bobrow's Ch. 8/9 figures stack the inclination (tilt) angle, the attitude error, the body angular velocities,
the wheel angular velocities and the motor torques over one time axis in seconds. :func:`plot_run` draws
whatever panels a robot chooses in that style, one subplot per panel, in the panels' order; the panels have
the shape of :meth:`cubli_mj.robot.RobotSpec.log_series`, ``{panel title: {line name: (N,) array}}``.

The figure is built on :class:`matplotlib.figure.Figure` directly, never through ``pyplot``: no global figure
registry or backend state is touched, so plotting is safe from worker threads and from the CLI, and leaves
nothing open behind it. The PNG is written to a temporary file next to its destination and renamed into
place, so an interrupted write never leaves a file that looks complete.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from cubli_mj.fileio import atomic_path

#: resolution of the written PNG [dots per inch]
DPI = 150
#: figure width and height per panel [in]; the title and the time axis add FIGURE_MARGIN_IN to the height
FIGURE_WIDTH_IN = 8.0
PANEL_HEIGHT_IN = 1.8
FIGURE_MARGIN_IN = 0.8
#: the panel annotated with the summary's settling band and time is the first whose title starts with this
TILT_PANEL_PREFIX = "tilt"


def plot_run(
    run_dir: Path,
    panels: dict[str, dict[str, np.ndarray]],
    t: np.ndarray,
    title: str,
    out: Path,
    *,
    summary: dict | None = None,
) -> Path:
    """Draw ``panels`` over the time ``t`` [s] as a PNG at ``run_dir / out`` and return that path.

    ``out`` is taken relative to ``run_dir`` (an absolute ``out`` is used as it is); the file is always PNG,
    whatever its suffix. The figure is :func:`run_figure`'s; nothing is written when it raises.
    """
    path = Path(run_dir) / out
    run_figure(panels, t, title, summary=summary, path=path)
    return path


def run_figure(
    panels: dict[str, dict[str, np.ndarray]],
    t: np.ndarray,
    title: str,
    *,
    summary: dict | None = None,
    path: Path | None = None,
) -> Figure:
    """The figure of a run: ``panels`` over the time ``t`` [s], written as PNG to ``path`` when given.

    One subplot per panel, in order, its title as the y label and a legend of its line names; the panels share
    the x axis "time [s]", and ``title`` heads the figure.

    With a run's ``summary`` (as in ``summary.json``), the tilt panel (the first whose title starts with
    "tilt") gets a dashed horizontal line at ``summary["settling_band_deg"]`` and, when the run settled, a
    dotted vertical line at ``summary["settling_time_s"]``.

    Raises ``ValueError`` when ``t`` is not one-dimensional, there are no panels, a panel has no lines, a
    line does not have ``len(t)`` samples (the message names the panel and the line), or a summary is given
    but no panel is a tilt panel. Nothing is written then.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t has shape {t.shape}, expected (N,)")
    series = _validated(panels, len(t))
    tilt_panel = _tilt_panel(series) if summary is not None else None

    fig = Figure(figsize=(FIGURE_WIDTH_IN, PANEL_HEIGHT_IN * len(series) + FIGURE_MARGIN_IN), layout="constrained")
    fig.suptitle(title)
    axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (panel, lines) in zip(axes, series.items()):
        for name, values in lines.items():
            ax.plot(t, values, linewidth=1.0, label=name)
        if panel == tilt_panel:
            _annotate_settling(ax, summary)
        ax.set_ylabel(panel)
        ax.grid(True, color="0.85", linewidth=0.6)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    axes[-1].set_xlabel("time [s]")
    if len(t):
        axes[-1].set_xlim(t[0], t[-1])
    fig.align_ylabels(axes)
    if path is not None:
        _write_png_atomically(fig, Path(path))
    return fig


def _validated(panels: dict[str, dict[str, np.ndarray]], n: int) -> dict[str, dict[str, np.ndarray]]:
    """``panels`` with every line as a float array of shape ``(n,)``; ValueError naming what does not fit."""
    if not panels:
        raise ValueError("no panels to plot")
    series: dict[str, dict[str, np.ndarray]] = {}
    for panel, lines in panels.items():
        if not lines:
            raise ValueError(f"panel {panel!r} has no lines")
        series[panel] = {}
        for name, values in lines.items():
            values = np.asarray(values, dtype=float)
            if values.shape != (n,):
                raise ValueError(f"panel {panel!r}, line {name!r}: shape {values.shape}, expected ({n},) "
                                 "like t")
            series[panel][name] = values
    return series


def _tilt_panel(series: dict[str, dict[str, np.ndarray]]) -> str:
    """Title of the panel that carries the settling annotations."""
    for panel in series:
        if panel.lower().startswith(TILT_PANEL_PREFIX):
            return panel
    raise ValueError(f"a summary was given but no panel title starts with {TILT_PANEL_PREFIX!r} to annotate; "
                     f"panels: {', '.join(map(repr, series))}")


def _annotate_settling(ax: Axes, summary: dict) -> None:
    """The settling band (dashed) and, if the run settled, the settling time (dotted), both in the legend."""
    band = summary["settling_band_deg"]
    ax.axhline(band, color="0.3", linestyle="--", linewidth=0.9, label=f"settling band {band:.3g} deg")
    settled = summary["settling_time_s"]
    if settled is not None:
        ax.axvline(settled, color="0.3", linestyle=":", linewidth=1.2, label=f"settled at {settled:.3g} s")


def _write_png_atomically(fig: Figure, path: Path) -> None:
    """Save ``fig`` as PNG via a temporary file renamed onto ``path`` (see ``fileio.atomic_path``)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
