"""Square figures: error along the path (thesis figs 7.1-7.4) and the magnified x-y path."""

from pathlib import Path

import numpy as np

from cornerlab.plots.figures import new_figure, save_figure


def plot_error_along_path(progress_m, errors_m, side, label, path: Path, title: str):
    """Path error against distance travelled along the square, one colour per side."""
    fig, ax = new_figure(figsize=(8, 3.5))
    for k in np.unique(side[side >= 0]):
        m = side == k
        ax.plot(progress_m[m] * 100, errors_m[m] * 1e6, ".", ms=2, label=f"side {k + 1}")
    ax.set_xlabel("distance along the square [cm]")
    ax.set_ylabel(f"{label} path error [um]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, markerscale=4)
    return save_figure(fig, path)


def plot_xy_magnified(corners, measured_xyz, errors_vec, magnification, label, path: Path,
                      title: str):
    """The nominal square and the measured path with its deviation magnified."""
    fig, ax = new_figure(figsize=(5.5, 5.5))
    c = np.asarray(corners)
    ax.plot(c[:, 0], c[:, 1], "k-", lw=1, label="nominal path")
    nominal_foot = measured_xyz - errors_vec
    shown = nominal_foot + magnification * errors_vec
    ax.plot(shown[:, 0], shown[:, 1], "-", lw=0.8, label=f"{label}, error x{magnification:g}")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)
