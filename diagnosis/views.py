"""The views of the residuals that reveal causes (plots).

  velocity      torque residual against velocity, coloured by direction: friction is a
                step at v = 0 and a slope; backlash and delay make loops at reversals;
  acceleration  torque residual against acceleration: wrong inertia / payload;
  gravity       torque residual against the belief's gravity torque: payload, balancer;
  rest          camera residual at rest against the configuration: kinematic errors
                (offsets, lengths, registration) are static and configuration-dependent;
  time shift    cross-correlation of the encoder residual with velocity: a delay is a
                residual proportional to velocity;
  frequency     spectrum of the encoder residual: elasticity rings at its resonance;
  link          link-encoder residual over time and against torque (where a robot has
                link encoders).
"""

from pathlib import Path

import numpy as np

from cornerlab.plots.figures import new_figure, save_figure


def plot_residual_views(out_dir: Path, signals, res, belief, tag="nominal") -> list[Path]:
    from cornerlab.kinematics.dynamics import RobotDynamics
    from cornerlab.models.robot_plant import make_robot_plant

    out_dir = Path(out_dir)
    files = []
    n = min(3, signals.q.shape[1])
    k = len(res.t)
    v, a = signals.qd[:k], signals.qdd[:k]

    fig, axes = new_figure(2, n, figsize=(4 * n, 6.5), squeeze=False)
    for j in range(n):
        ax = axes[0][j]
        pos = v[:, j] > 0
        ax.plot(v[pos, j], res.torque[pos, j], ".", ms=1.5, label="v > 0")
        ax.plot(v[~pos, j], res.torque[~pos, j], ".", ms=1.5, label="v < 0")
        ax.set_title(f"joint {j + 1}: torque residual vs velocity")
        ax.set_xlabel("velocity [rad/s]")
        ax.set_ylabel("N m")
        ax.legend(fontsize=7, markerscale=4)
        ax = axes[1][j]
        ax.plot(a[:, j], res.torque[:, j], ".", ms=1.5)
        ax.set_title(f"joint {j + 1}: vs acceleration")
        ax.set_xlabel("acceleration [rad/s^2]")
        ax.set_ylabel("N m")
    files.append(save_figure(fig, out_dir / f"{tag}_torque_vs_velocity_acceleration.png"))

    dyn = RobotDynamics(make_robot_plant(belief))
    g = np.array([dyn.gravity(q) for q in signals.q[:k:5]])
    fig, axes = new_figure(1, n, figsize=(4 * n, 3.5), squeeze=False)
    for j in range(n):
        axes[0][j].plot(g[:, j], res.torque[::5, j][: len(g)], ".", ms=2)
        axes[0][j].set_title(f"joint {j + 1}: torque residual vs gravity torque")
        axes[0][j].set_xlabel("belief G(q) [N m]")
    files.append(save_figure(fig, out_dir / f"{tag}_torque_vs_gravity.png"))

    # Time shift: correlation of the encoder residual with velocity at lags.
    fig, ax = new_figure(figsize=(6, 3.5))
    lags = np.arange(-15, 16)
    for j in range(n):
        r, vj = res.encoder[:, j], v[:, j]
        if np.std(r) == 0 or np.std(vj) == 0:
            continue
        c = [np.corrcoef(np.roll(vj, L)[20:-20], r[20:-20])[0, 1] for L in lags]
        ax.plot(lags, c, "o-", ms=3, label=f"joint {j + 1}")
    ax.set_xlabel("velocity shifted by [samples]")
    ax.set_ylabel("corr(encoder residual, velocity)")
    ax.set_title("time shift: a delay correlates with velocity")
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / f"{tag}_time_shift.png"))

    fig, ax = new_figure(figsize=(6, 3.5))
    for j in range(n):
        r = res.encoder[:, j] - np.mean(res.encoder[:, j])
        if not np.any(r):
            continue
        spec = np.abs(np.fft.rfft(r * np.hanning(len(r))))
        f = np.fft.rfftfreq(len(r), signals.period)
        ax.semilogy(f[1:], spec[1:] + 1e-30, lw=0.8, label=f"joint {j + 1}")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|FFT| encoder residual")
    ax.set_title("frequency: resonances and periodic errors")
    ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / f"{tag}_frequency.png"))

    if res.link is not None and np.isfinite(res.link).any():
        # Link encoders (KUKA KR300 axes 1-3): the link minus the replayed link, over time
        # and against the gear torque (an elastic gear is a slope, backlash a step).
        cols = [j for j in range(res.link.shape[1]) if np.isfinite(res.link[:, j]).all()]
        fig, axes = new_figure(2, len(cols), figsize=(4 * len(cols), 6.5), squeeze=False)
        for c, j in enumerate(cols):
            axes[0][c].plot(res.t, np.degrees(res.link[:, j]), lw=0.7)
            axes[0][c].set_title(f"joint {j + 1}: link encoder residual")
            axes[0][c].set_xlabel("t [s]")
            axes[0][c].set_ylabel("deg")
            axes[1][c].plot(signals.tau[:k, j], np.degrees(res.link[:, j]), ".", ms=1.5)
            axes[1][c].set_xlabel("torque [N m]")
            axes[1][c].set_ylabel("deg")
        files.append(save_figure(fig, out_dir / f"{tag}_link.png"))

    if res.camera is not None:
        speed = np.linalg.norm(np.column_stack([np.interp(res.camera_t, res.t, v[:, j])
                                                for j in range(v.shape[1])]), axis=1)
        rest = speed < 1e-3
        fig, axes = new_figure(1, 2, figsize=(10, 3.8), squeeze=False)
        ax = axes[0][0]
        for i, name in enumerate("xyz"):
            ax.plot(res.camera_t, res.camera[:, i] * 1e6, lw=0.6, label=name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("camera residual [um]")
        ax.legend(fontsize=8)
        ax.set_title("camera minus replay")
        ax = axes[0][1]
        q1 = np.interp(res.camera_t, res.t, signals.q[:k, 1])
        ax.plot(q1[rest], np.linalg.norm(res.camera[rest], axis=1) * 1e6, ".", ms=2)
        ax.set_xlabel("q2 at rest [rad]")
        ax.set_ylabel("|residual| at rest [um]")
        ax.set_title("at rest: static, configuration-dependent errors")
        files.append(save_figure(fig, out_dir / f"{tag}_camera.png"))
    return files
