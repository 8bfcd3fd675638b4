"""The real KUKA KR300 runs: import, nominal replay, diagnosis on one run, score on the other.

The data are not part of the repository (../shared/datasets/kuka_kr300/, or the folder
named by the environment variable CORNERLAB_KUKA_DATA; source
JonasWeigand/Robot_Identification, MIT licence). `run_kuka_study(out_dir)`:

1. imports runs A and B (importers/kuka_kr300.py) into out_dir/runs/;
2. `diagnose` on A, `score` its extended model on B, and the reverse;
3. figures: the nominal model's residuals per axis, the link encoders' clock and
   offsets, the axis-2 counterbalance the diagnosis names, the per-axis gains on the
   unseen run; and the checks against the authors' own parameters (para);
4. summary.json and summary.md (the README section's numbers).
"""

import json
import math
import os
import time
from pathlib import Path

import numpy as np

DATA_ENV = "CORNERLAB_KUKA_DATA"
RUN_NAMES = ("A", "B")


def default_data_dir() -> Path:
    """$CORNERLAB_KUKA_DATA, else ../shared/datasets/kuka_kr300 beside the checkout."""
    if os.environ.get(DATA_ENV):
        return Path(os.environ[DATA_ENV])
    return Path(__file__).resolve().parents[2] / "shared" / "datasets" / "kuka_kr300"


def find_runs(data_dir=None) -> dict:
    """{"A": folder, "B": folder}; FileNotFoundError says where it looked and why."""
    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    found = {}
    for name in RUN_NAMES:
        folder = data_dir / name
        if not any(folder.glob("*.mat")):
            raise FileNotFoundError(
                f"KUKA KR300 run {name}: no .mat file in {folder}. Get the recordings from "
                "github.com/JonasWeigand/Robot_Identification (data/recorded_trajectories/, "
                "'2020-10-21 10s FF A 08ms' -> A/, '... B 08ms' -> B/) and point "
                f"{DATA_ENV} at the folder holding A/ and B/")
        found[name] = folder
    return found


def _fit_and_score(fit: str, test: str, runs: dict, out: Path, progress: bool) -> dict:
    """One half of the study (a case of the engine, module level: it is pickled): the
    diagnosis of run `fit` and its extended model scored on run `test`."""
    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.score import score

    t0 = time.perf_counter()
    report = diagnose([runs[fit]], out / f"diagnose_{fit}", progress=progress)
    report.pop("_extended", None)
    wall = {f"diagnose_{fit}": time.perf_counter() - t0}
    t0 = time.perf_counter()
    sc = score([runs[test]], report["extended_model"], out / f"score_{fit}_on_{test}",
               progress=progress, keep_residuals=True)
    wall[f"score_{fit}_on_{test}"] = time.perf_counter() - t0
    return {"report": report, "score": sc, "wall_seconds": wall}


def run_kuka_study(out_dir, data_dir=None, *, progress=True, workers=None,
                   scheduler=None) -> dict:
    """Both runs diagnosed, each scored on the other: the two halves are cases of the
    Dask engine (`workers` local processes, default 2; workers=1 in this process; or the
    cluster at `scheduler`)."""
    from cornerlab.importers.kuka_kr300 import import_kuka_run
    from cornerlab.runs.atomic import write_text_atomic
    from cornerlab.sweeps.engine import run_cases

    wall0 = time.perf_counter()
    out = Path(out_dir)
    sources = find_runs(data_dir)
    runs = {name: import_kuka_run(src, out / "runs" / name, overwrite=True)
            for name, src in sources.items()}
    summary = {"runs": {k: str(v) for k, v in runs.items()}, "wall_seconds": {}}
    pairs = (("A", "B"), ("B", "A"))
    inline = workers == 1 and not scheduler
    # On workers the engine's bar shows the halves (bars from two processes interleave).
    outcomes, _ = run_cases(_fit_and_score, [(fit, test, runs, out, progress and inline)
                                             for fit, test in pairs],
                            keys=[f"{fit}->{test}" for fit, test in pairs], workers=workers,
                            scheduler=scheduler, progress=progress,
                            description="KR300 diagnoses", inline=inline)
    failed = [f"{o.key}: {o.error}" for o in outcomes if not o.ok]
    if failed:
        raise RuntimeError(f"KR300 study: {'; '.join(failed)}")
    diagnoses, scores = {}, {}
    for (fit, test), outcome in zip(pairs, outcomes, strict=True):
        diagnoses[fit] = outcome.value["report"]
        scores[f"{fit}->{test}"] = outcome.value["score"]
        summary["wall_seconds"].update(outcome.value["wall_seconds"])
    summary["diagnoses"] = {k: _diagnosis_summary(v) for k, v in diagnoses.items()}
    summary["scores"] = {k: {key: v[key] for key in ("rms", "nominal_rms", "gain", "joint_rms")}
                         for k, v in scores.items()}
    residuals_nominal = {test: scores[f"{fit}->{test}"]["_residuals"][str(runs[test])][1]
                         for fit, test in (("A", "B"), ("B", "A"))}
    residuals_extended = {test: scores[f"{fit}->{test}"]["_residuals"][str(runs[test])][0]
                          for fit, test in (("A", "B"), ("B", "A"))}
    summary["checks"] = para_checks(runs, diagnoses)
    summary["cause_spread"] = cause_spread(diagnoses)
    summary["unexplained"] = {name: d.get("unexplained", []) for name, d in diagnoses.items()}
    summary["aliases"] = {name: d.get("aliases", []) for name, d in diagnoses.items()}
    summary["rejected"] = {name: d.get("rejected", []) for name, d in diagnoses.items()}
    figures = [plot_nominal_residuals(out, residuals_nominal),
               plot_link_clock(out, runs),
               plot_counterbalance(out, runs, diagnoses),
               plot_unseen_gains(out, summary["scores"], residuals_nominal, residuals_extended)]
    summary["figures"] = [f.name for f in figures]
    summary["wall_seconds"]["total"] = time.perf_counter() - wall0
    from cornerlab.diagnosis.diagnose import to_json

    write_text_atomic(out / "summary.json", to_json(summary))
    write_text_atomic(out / "summary.md", summary_markdown(summary))
    return summary


def cause_spread(diagnoses) -> list:
    """Per cause and parameter: the value fitted on each run with its sigma, and the
    spread between the runs next to the sigmas (a cause that is the robot gives the same
    value on both runs within a few sigma; a cause that absorbs one run's structure does
    not). Causes named on one run only are listed with the other run's value None."""
    names = sorted(diagnoses)
    keys = {}
    for name in names:
        for c in diagnoses[name]["causes"]:
            keys.setdefault((c["effect"], c["joint"]), {})[name] = c
    rows = []
    for (effect, joint), per_run in sorted(keys.items(), key=lambda kv: (kv[0][0],
                                                                         kv[0][1] or 0)):
        params = sorted({p for c in per_run.values() for p, v in c["parameters"].items()
                         if isinstance(v, (int, float))})
        for p in params:
            values = {n: per_run[n]["parameters"].get(p) if n in per_run else None
                      for n in names}
            sigmas = {n: per_run[n]["uncertainty"].get(p) if n in per_run else None
                      for n in names}
            row = {"effect": effect, "joint": joint, "parameter": p, "value": values,
                   "sigma": sigmas, "spread": None, "spread_in_sigma": None}
            v = [values[n] for n in names if values[n] is not None]
            s = [sigmas[n] or 0.0 for n in names if values[n] is not None]
            if len(v) == len(names) >= 2:
                row["spread"] = float(max(v) - min(v))
                combined = float(np.sqrt(np.sum(np.square(s))))
                row["spread_in_sigma"] = row["spread"] / combined if combined > 0 else None
            rows.append(row)
    return rows


def _diagnosis_summary(report) -> dict:
    keep = ("nominal_rms", "extended_rms", "gain", "gain_kind", "causes", "aliases",
            "rejected", "unexplained", "link_clock_offset_s", "extended_model",
            "wall_seconds")
    return {k: report.get(k) for k in keep}


# ---------------------------------------------------------------------------------------
# checks against the authors' parameters (para): one opinion, not the truth
# ---------------------------------------------------------------------------------------
def para_checks(runs, diagnoses) -> dict:
    """The findings next to the authors' para struct (u, J_mr, c_rad, q_back, f_*)."""
    from cornerlab.diagnosis.signals import signals_from_run
    from cornerlab.models.robot_params import load_robot
    from cornerlab.runs.run_format import read_run

    nominal = load_robot("kr300")
    out = {"stiffness": {}, "friction_at_0.3_rad_s": {}, "wrist_inertia": {}}
    for name, folder in runs.items():
        run = read_run(folder)
        para = {k[5:]: json.loads(v) for k, v in run.meta.extra.items() if k.startswith("para_")}
        sig = signals_from_run(run, nominal, holdout_fraction=1.0, name=name)
        out["stiffness"][name] = gear_stiffness(sig, nominal, para)
        out["wrist_inertia"][name] = wrist_inertia(run, nominal, para)
        extended = load_robot(diagnoses[name]["extended_model"])
        out["friction_at_0.3_rad_s"][name] = friction_comparison(nominal, extended, para)
        out["para"] = para
    return out


def gear_stiffness(sig, belief, para) -> dict:
    """k per link-encoder axis from q_link - q = c - tau_gear / k (whole run, the link
    clock removed), next to para.c_rad_ff."""
    from cornerlab.diagnosis.channels import gear_torque, link_joints_of

    tau_t = gear_torque(sig, belief, 0)
    out = {}
    for j in link_joints_of([sig]):
        x = sig.q_link[:, j] - sig.q[:, j]
        X = np.column_stack([np.ones(len(x)), -tau_t[:, j]])
        (c, compliance), *_ = np.linalg.lstsq(X, x, rcond=None)
        res = x - X @ np.array([c, compliance])
        out[j + 1] = {"stiffness": float(1.0 / compliance) if compliance > 0 else float("inf"),
                      "offset_rad": float(c), "residual_rms_rad": float(np.std(res)),
                      "para_c_rad_ff": float(para["c_rad_ff"][j])}
    return out


def wrist_inertia(run, belief, para, band=(8.0, 20.0)) -> dict:
    """Effective inertia of axes 4-6 seen by the drive: |tau / velocity| / omega at
    8-20 Hz (where the wrist's torque-to-velocity response is inertial, phase near +90
    deg), joint side, next to the model's N^2 J_rotor and para's N^2 J_mr."""
    from scipy.signal import csd, welch

    q = run.matrix("q")
    v = np.vstack([np.zeros((1, q.shape[1])), np.diff(q, axis=0) / run.meta.period])
    tau = run.matrix("tau")
    fs = 1.0 / run.meta.period
    out = {}
    for j in (3, 4, 5):
        f, sxy = csd(v[:, j], tau[:, j], fs=fs, nperseg=256)
        _, sxx = welch(v[:, j], fs=fs, nperseg=256)
        sel = (f >= band[0]) & (f <= band[1])
        inertia = float(np.median(np.abs(sxy[sel] / sxx[sel]) / (2 * np.pi * f[sel])))
        n = belief.joints[j].gear_ratio
        out[j + 1] = {"effective_inertia": inertia,
                      "model_rotor": float(n ** 2 * belief.joints[j].rotor_inertia),
                      "para_rotor": float(n ** 2 * para["J_mr"][j])}
    return out


def para_friction(para, j, v):
    """The authors' joint-side friction (their simulation law): f_asym + f_vis v +
    f_coul tanh(s_f v) + f_a tanh(f_b v), s_f = 1."""
    return (para["f_asym"][j] + para["f_vis"][j] * v + para["f_coul"][j] * np.tanh(v)
            + para["f_a"][j] * np.tanh(para["f_b"][j] * v))


def friction_comparison(nominal, extended, para, speed=0.3) -> dict:
    from cornerlab.systems.robot_friction import FrictionArrays

    v = np.array([[speed] * nominal.num_joints, [-speed] * nominal.num_joints])
    out = {}
    for j in range(3):
        out[j + 1] = {
            "nominal": FrictionArrays(nominal.friction).torque(v)[:, j].tolist(),
            "diagnosed": FrictionArrays(extended.friction).torque(v)[:, j].tolist(),
            "para": [float(para_friction(para, j, speed)), float(para_friction(para, j, -speed))],
        }
    return out


# ---------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------
def plot_nominal_residuals(out, residuals_nominal):
    from cornerlab.plots.figures import new_figure, save_figure

    fig, axes = new_figure(3, 2, figsize=(13, 11), squeeze=False, layout="constrained")
    for c, (name, res) in enumerate(sorted(residuals_nominal.items())):
        for j in range(res.encoder.shape[1]):
            axes[0][c].plot(res.t, np.degrees(res.encoder[:, j]), lw=0.7, label=f"axis {j + 1}")
            axes[1][c].plot(res.t, res.torque[:, j] / 1e3, lw=0.5, label=f"axis {j + 1}")
        for j in range(res.link.shape[1]):
            if np.isfinite(res.link[:, j]).all():
                axes[2][c].plot(res.t, np.degrees(res.link[:, j]), lw=0.7, label=f"axis {j + 1}")
        axes[0][c].set_title(f"run {name}: motor encoder, measured - replayed (nominal)")
        axes[0][c].set_ylabel("deg")
        axes[1][c].set_title(f"run {name}: torque, measured - replayed")
        axes[1][c].set_ylabel("kN m (joint side)")
        axes[2][c].set_title(f"run {name}: link encoder, measured - replayed")
        axes[2][c].set_ylabel("deg")
        axes[2][c].set_xlabel("t [s]")
        for r in range(3):
            axes[r][c].legend(fontsize=6, ncol=3)
    return save_figure(fig, Path(out) / "kuka_nominal_residuals.png")


def plot_link_clock(out, runs):
    """Link minus motor encoder: the raw difference is -d x velocity (a clock offset of
    the link encoders); with the clock removed the offsets and a small, hysteretic
    torque dependence are left."""
    from cornerlab.diagnosis.channels import gear_torque
    from cornerlab.diagnosis.signals import signals_from_run
    from cornerlab.models.robot_params import load_robot
    from cornerlab.plots.figures import new_figure, save_figure
    from cornerlab.runs.run_format import read_run

    belief = load_robot("kr300")
    run = read_run(runs["A"])
    raw = signals_from_run(run, belief, holdout_fraction=1.0, estimate_clock=False)
    aligned = signals_from_run(run, belief, holdout_fraction=1.0)
    tau_t = gear_torque(aligned, belief, 0)
    d = aligned.link_clock_offset
    fig, axes = new_figure(2, 3, figsize=(13, 8.5), squeeze=False, layout="constrained")
    for j in range(3):
        x = raw.q_link[:, j] - raw.q[:, j]
        ax = axes[0][j]
        ax.plot(raw.qd[:, j], x * 1e3, ".", ms=1.5)
        vv = np.linspace(raw.qd[:, j].min(), raw.qd[:, j].max(), 10)
        ax.plot(vv, (np.median(x) - d * vv) * 1e3, "r-", lw=1,
                label=f"-{d * 1e3:.2f} ms x velocity")
        ax.set_title(f"run A axis {j + 1}: link - motor, as logged")
        ax.set_xlabel("velocity [rad/s]")
        ax.set_ylabel("mrad")
        ax.legend(fontsize=7)
        ax = axes[1][j]
        ax.plot(tau_t[:, j] / 1e3, (aligned.q_link[:, j] - aligned.q[:, j]) * 1e3, ".", ms=1.5)
        ax.set_title(f"axis {j + 1}: link clock removed")
        ax.set_xlabel("gear torque [kN m]")
        ax.set_ylabel("mrad")
    return save_figure(fig, Path(out) / "kuka_link_clock.png")


def plot_counterbalance(out, runs, diagnoses):
    """Axis 2: the nominal model's torque residual against q2 in both runs, the static
    torques the two diagnoses fitted, and the source's gas-spring counterbalance."""
    from cornerlab.diagnosis.channels import dynamics_residual
    from cornerlab.diagnosis.signals import signals_from_run
    from cornerlab.models.robot_params import load_robot
    from cornerlab.plots.figures import new_figure, save_figure
    from cornerlab.runs.run_format import read_run

    belief = load_robot("kr300")
    fig, ax = new_figure(figsize=(8, 4.5), layout="constrained")
    lo, hi = np.inf, -np.inf
    for name, folder in sorted(runs.items()):
        sig = signals_from_run(read_run(folder), belief, holdout_fraction=1.0)
        r = dynamics_residual([sig], belief, 0)[:, 1]
        q2 = sig.q[:, 1]
        lo, hi = min(lo, q2.min()), max(hi, q2.max())
        ax.plot(np.degrees(q2), -r / 1e3, ".", ms=1.2, label=f"run {name}: -(measured - model)")
    q = np.linspace(lo - 0.05, hi + 0.05, 200)
    for name, rep in sorted(diagnoses.items()):
        for c in rep["causes"]:
            if c["effect"] == "static_torque" and c["joint"] == 2:
                p = c["parameters"]
                tau = p["sin_amplitude"] * np.sin(q) + p["cos_amplitude"] * np.cos(q)
                ax.plot(np.degrees(q), tau / 1e3, lw=2, label=f"static_torque[2] fitted on {name}")
    ax.plot(np.degrees(q), -source_counterbalance(q) / 1e3, "k--", lw=1.5,
            label="source's gas-spring model (sign as applied)")
    ax.set_xlabel("q2 [deg]")
    ax.set_ylabel("torque on joint 2 [kN m]")
    ax.set_title("axis 2: what the nominal model lacks, against the configuration")
    ax.legend(fontsize=7)
    return save_figure(fig, Path(out) / "kuka_counterbalance.png")


def source_counterbalance(q2):
    """The source's hydraulic weight counterbalance (hydraulic_weight_counterbalance.m),
    re-derived here from its stated geometry and gas figures: the torque its model ADDS
    to the gravity load of joint 2, N m, at KUKA axis angle q2 (rad)."""
    anchor, lever = 0.8, 0.2  # m: spring anchor to axis 2 on link 1, on link 2
    area = math.pi * (0.055 ** 2 - 0.030 ** 2) / 4.0  # piston minus rod, m^2
    gas = 1.01 * 296.8 * 328.0 * 2 * 0.0795  # Z R T m of the nitrogen, J
    v_max = 2 * 0.00048  # m^3
    delta = np.asarray(q2, float) + math.radians(95.0)
    length = np.sqrt(anchor ** 2 + lever ** 2 - 2 * anchor * lever * np.cos(delta))
    stroke = length - (anchor - lever)
    arm = np.sin(delta) * anchor * lever / length
    return arm * gas / (v_max - stroke * area) * area


def plot_unseen_gains(out, scores, residuals_nominal, residuals_extended):
    from cornerlab.plots.figures import new_figure, save_figure

    fig, axes = new_figure(2, 2, figsize=(12, 8.5), squeeze=False, layout="constrained")
    for c, key in enumerate(sorted(scores)):
        test = key.split("->")[1]
        jr = scores[key]["joint_rms"]
        per = next(iter(jr.values()))
        axis = np.arange(1, len(per["nominal"]["torque"]) + 1)
        for r, (channel, scale, unit) in enumerate((("torque", 1e-3, "kN m"),
                                                    ("encoder", 180 / math.pi, "deg"))):
            ax = axes[r][c]
            ax.bar(axis - 0.2, np.array(per["nominal"][channel]) * scale, 0.4, label="nominal")
            ax.bar(axis + 0.2, np.array(per["model"][channel]) * scale, 0.4,
                   label=f"extended (fitted on {key.split('->')[0]})")
            ax.set_xticks(axis)
            ax.set_xlabel("axis")
            ax.set_ylabel(f"RMS {channel} residual [{unit}]")
            ax.set_title(f"run {test}, never fitted: gain {channel} "
                         f"{scores[key]['gain'][channel]:+.0%}")
            ax.legend(fontsize=7)
    return save_figure(fig, Path(out) / "kuka_unseen_gains.png")


# ---------------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------------
def _fmt(x, spec=".4g"):
    if x is None or isinstance(x, str) or not np.isfinite(x):
        return "–"
    return format(x, spec)


def summary_markdown(summary) -> str:
    lines = ["# KUKA KR300: diagnosis on real runs", ""]
    lines += ["| fitted on -> scored on | channel | nominal RMS | extended RMS | gain |",
              "|---|---|---|---|---|"]
    for key, sc in sorted(summary["scores"].items()):
        for ch in sorted(sc["nominal_rms"]):
            lines.append(f"| {key} | {ch} | {sc['nominal_rms'][ch]:.4g} | "
                         f"{sc['rms'].get(ch, float('nan')):.4g} | "
                         f"{sc['gain'].get(ch, float('nan')):+.1%} |")
    for name, d in sorted(summary["diagnoses"].items()):
        lines += ["", f"## Causes named on run {name}", ""]
        for c in d["causes"]:
            params = ", ".join(f"{k} = {_fmt(v)} ± {_fmt(c['uncertainty'].get(k), '.2g')}"
                               for k, v in c["parameters"].items())
            lines.append(f"* {c['effect']} joint {c['joint']} ({c['channel']}): {params}")
        for v in (d.get("link_clock_offset_s") or {}).values():
            lines.append(f"* link encoder clock offset: {v * 1e3:.2f} ms")
    lines += ["", "## Fitted values on each run and their spread", "",
              "| cause | parameter | " + " | ".join(f"run {n} (± σ)" for n in
                                                   sorted(summary["diagnoses"]))
              + " | spread | spread / σ |", "|---|---|" + "---|" * (
                  len(summary["diagnoses"]) + 2)]
    for r in summary.get("cause_spread", []):
        cells = [f"{_fmt(r['value'][n])} ± {_fmt(r['sigma'][n], '.2g')}"
                 if r["value"][n] is not None else "not named"
                 for n in sorted(summary["diagnoses"])]
        joint = f" joint {r['joint']}" if r["joint"] else ""
        lines.append(f"| {r['effect']}{joint} | {r['parameter']} | " + " | ".join(cells)
                     + f" | {_fmt(r['spread'])} | {_fmt(r['spread_in_sigma'], '.1f')} |")
    from cornerlab.diagnosis.diagnose import describe_unexplained

    for name, rows in sorted(summary.get("unexplained", {}).items()):
        lines += ["", f"## Unexplained after the extension (run {name})", ""]
        lines += [f"* {describe_unexplained(u)}" for u in rows] or ["Nothing."]
    lines += ["", "## Wall times", ""]
    for k, v in summary["wall_seconds"].items():
        lines.append(f"* {k}: {v:.1f} s")
    for f in summary["figures"]:
        lines += ["", f"![{f}]({f})"]
    return "\n".join(lines) + "\n"
