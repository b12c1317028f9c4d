# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Figures equivalent to the paper's Figs. 1-5 (matplotlib, Agg backend)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deepc_ros.config import DT_S  # noqa: E402
from deepc_ros.metrics import settle_steps  # noqa: E402
from deepc_ros.studies import presentation  # noqa: E402

if TYPE_CHECKING:
    from deepc_ros.sim.loop import Trajectory
    from deepc_ros.studies.settings import StudyConfig

__all__ = [
    "identification_figure", "tracking_figure", "input_figure", "study_figures",
    "study_figure_files",
]


def _hours(k: np.ndarray) -> np.ndarray:
    return np.asarray(k) * DT_S / 3600.0


def identification_figure(traj: "Trajectory", path: Path) -> None:
    """Fig. 1 (the paper's fig. wea): inputs, disturbances and output of the identification run.

    Parameters
    ----------
    traj : Trajectory
        A closed-loop run; its identification phase is drawn.
    path : Path
        The PNG file written.
    """
    sel = np.array([p == "identification" for p in traj.phase])
    h = _hours(traj.k[sel]) / 24.0
    fig, ax = plt.subplots(5, 1, figsize=(8, 9), sharex=True)
    ax[0].step(h, traj.u[sel], where="post", lw=0.6, color="k")
    ax[0].set_ylabel("heating [W]")
    ax[1].plot(h, traj.y_measured[sel], lw=0.6, color="k")
    ax[1].set_ylabel("zone temp. [°C]")
    ax[2].plot(h, traj.w[sel, 0], lw=0.8, color="k")
    ax[2].set_ylabel("ambient [°C]")
    ax[3].plot(h, traj.w[sel, 1], lw=0.8, color="k")
    ax[3].set_ylabel("solar [W/m²]")
    ax[4].step(h, traj.w[sel, 2], where="post", lw=0.8, color="k")
    ax[4].set_ylabel("internal gains [-]")
    ax[4].set_xlabel("time [days]")
    fig.suptitle("Identification experiment (data of the Hankel matrices and the ARX fit)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tracking_figure(trajs: dict[str, "Trajectory"], path: Path, title: str,
                    settle_h: float) -> None:
    """Figs. 2/4 (fig. allY / allYnoin): zone temperature (black), reference (gray) per controller.

    Parameters
    ----------
    trajs : dict of str to Trajectory
        Method name -> its run of one scenario; one panel per method, in this order.
    path : Path
        The PNG file written.
    title : str
        The figure's title.
    settle_h : float
        Hours of control left out at the start of each run (the settling time).
    """
    fig, ax = plt.subplots(len(trajs), 1, figsize=(8, 2.0 * len(trajs) + 0.8), sharex=True,
                           squeeze=False)
    for a, (m, tr) in zip(ax[:, 0], trajs.items()):
        sel = tr.control_mask()
        sel[np.flatnonzero(sel)[:settle_steps(settle_h)]] = False
        h = _hours(tr.k[sel] - tr.k[sel][0]) / 24.0
        a.step(h, tr.reference[sel], where="post", color="0.6", lw=1.5, label="reference")
        a.plot(h, tr.y_true[sel], color="k", lw=0.7, label="zone temperature")
        a.set_ylabel(f"{presentation.label(m)}\n[°C]")
    ax[0, 0].legend(loc="upper right", fontsize=7)
    ax[-1, 0].set_xlabel(f"time after settling [days] ({settle_h:g} h excluded)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def input_figure(trajs: dict[str, "Trajectory"], path: Path, title: str, settle_h: float) -> None:
    """Figs. 3/5 (fig. allU / allUnoin): heating power per controller.

    Parameters
    ----------
    trajs : dict of str to Trajectory
        Method name -> its run of one scenario; one panel per method, in this order.
    path : Path
        The PNG file written.
    title : str
        The figure's title.
    settle_h : float
        Hours of control left out at the start of each run (the settling time).
    """
    fig, ax = plt.subplots(len(trajs), 1, figsize=(8, 2.0 * len(trajs) + 0.8), sharex=True,
                           squeeze=False)
    for a, (m, tr) in zip(ax[:, 0], trajs.items()):
        sel = tr.control_mask()
        sel[np.flatnonzero(sel)[:settle_steps(settle_h)]] = False
        h = _hours(tr.k[sel] - tr.k[sel][0]) / 24.0
        a.step(h, tr.u[sel], where="post", color="k", lw=0.6)
        a.set_ylim(-20, 620)
        a.set_ylabel(f"{presentation.label(m)}\n[W]")
    ax[-1, 0].set_xlabel(f"time after settling [days] ({settle_h:g} h excluded)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study_figures(trajs: dict[str, dict[str, "Trajectory"]], cfg: "StudyConfig",
                  out: Path) -> dict[str, str]:
    """Write the figures of a study (Figs. 1-5) into a folder.

    Parameters
    ----------
    trajs : dict of str to dict of str to Trajectory
        Scenario -> method name -> run; Fig. 1 uses the first run of the first scenario.
    cfg : StudyConfig
        The study's settings (``settle_hours``).
    out : Path
        The folder the PNG files are written to.

    Returns
    -------
    dict of str to str
        Caption -> file name (in ``out``), for the report.
    """
    figs = study_figure_files(list(trajs))
    files = iter(figs.values())  # Fig. 1, then tracking and inputs per scenario
    first_sc = next(iter(trajs))
    identification_figure(next(iter(trajs[first_sc].values())), out / next(files))
    for sc, by in trajs.items():
        label = _FIGURE_NUMBERS.get(sc, ("x", "x", sc))[2]
        tracking_figure(by, out / next(files), f"Reference tracking [°C], {label}",
                        cfg.settle_hours)
        input_figure(by, out / next(files), f"Control inputs [W], {label}", cfg.settle_hours)
    return figs


# scenario -> (tracking figure's number, inputs figure's number, label): the paper's Figs. 2-5
_FIGURE_NUMBERS = {"with_gains": ("2", "3", "with internal gains"),
                   "without_gains": ("4", "5", "without internal gains")}


def study_figure_files(scenarios: list[str]) -> dict[str, str]:
    """Captions and file names of a study's figures, in the order :func:`study_figures` writes them.

    Parameters
    ----------
    scenarios : list of str
        The study's scenarios, in order; Fig. 1 shows the identification data of the first.

    Returns
    -------
    dict of str to str
        Caption -> file name: Fig. 1, then per scenario its tracking and its inputs figure.

    Raises
    ------
    ValueError
        If ``scenarios`` is empty.
    """
    if not scenarios:
        raise ValueError("study_figure_files: no scenario; expected at least one (e.g. "
                         "['with_gains'])")
    figs = {f"Fig. 1: identification data ({scenarios[0]})": "fig1_identification.png"}
    for sc in scenarios:
        ny, nu, label = _FIGURE_NUMBERS.get(sc, ("x", "x", sc))
        figs[f"Fig. {ny}: tracking, {label}"] = f"fig{ny}_tracking_{sc}.png"
        figs[f"Fig. {nu}: inputs, {label}"] = f"fig{nu}_inputs_{sc}.png"
    return figs
