"""The named causes' parameters refined together by the replay.

The catalog's signatures are linearizations around the belief: a 3 mrad dead zone fitted
through a smoothed sign, friction doubled, a payload's own inertia left out. Once the
causes are named (and verified by replay), their parameters are refined together by
minimizing the replay error itself: scipy's bounded least squares over replays of the
extended model (diagnosis/replay.py), on the rows the diagnosis may use (fit and
select; the scored rows stay untouched), in the replay channels the causes show in.

  residual(theta) = [measured - replay(belief + causes(theta))] / noise   per column,

with each column's noise its robust level in the linear model's replay residual
(floored at 2 % of the channel's largest column RMS, as the channels whiten). The start
is the linear fit, the bounds are the catalog's admissible ones. Each parameter is
scaled by its size so one finite-difference step fits all.

Uncertainty: the Gauss-Newton covariance of the fit, (J^T J)^-1 times the reduced
chi-square, inflated by (1 + rho) / (1 - rho) for the residual's lag-one correlation
rho (a replay residual is not white: fewer independent samples than rows).

Speed: only the first `window_seconds` of each run are replayed; the Jacobian is taken
by forward differences (one replay per parameter) at the linear fit and kept for a
round of iterations (the chord method: one replay per iteration, `max_iterations`),
then taken again where that round ended for a second, shorter round and the
uncertainty.

Steps: the replayed encoders are quantized (2^17 counts per motor turn), so at a
parameter change of 0.1 % the replay barely moves and a finite difference there is
noise; the steps are 5 % of each parameter's size (friction +100 % hidden: the linear
fit's 1.25 % error comes down to 0.1-0.3 % per level).
"""

import dataclasses as dc

import numpy as np

# Whitening floor of a replay column, relative to its channel's largest column RMS.
FLOOR_FRACTION = 0.02
ABSOLUTE_FLOOR = {"encoder": 1e-8, "torque": 1e-3, "camera": 1e-6, "link": 1e-8}


@dc.dataclass
class RefineConfig:
    window_seconds: float = 6.0  # replayed part of each run (its start)
    max_iterations: int = 8  # replays after the Jacobian's
    jacobian_rounds: int = 2  # chord rounds, each from a Jacobian taken where it starts
    diff_step: float = 0.05  # relative to each parameter's scale


@dc.dataclass
class Refined:
    kept: list  # FittedEffect with refined params and stderr
    linear: dict  # cause key -> linear params
    model: object  # the extended model with refined parameters
    replays: int
    cost_linear: float
    cost_refined: float
    channels: list
    converged: bool
    message: str


def truncated_run(run, seconds):
    """The first `seconds` of a run (axis rows and camera samples), or the run itself."""
    import copy

    t = np.asarray(run.t)
    k = int(np.searchsorted(t, t[0] + seconds, side="right"))
    if k >= len(t):
        return run
    out = copy.copy(run)
    out.axis = {key: np.asarray(v)[:k] for key, v in run.axis.items()}
    if run.camera is not None:
        ct = np.asarray(run.camera["t"])
        keep = ct <= t[k - 1]
        out.camera = {key: np.asarray(v)[keep] for key, v in run.camera.items()}
    return out


def _columns(res, sig, channels, t_end):
    """The residual columns of the chosen channels on the unscored rows inside the
    window: {channel: (rows, columns)}."""
    k = len(res.t)
    rows = (sig.fit[:k] | (sig.select[:k] if sig.select is not None else False))
    rows = rows & (res.t <= t_end)
    out = {}
    for name in channels:
        if name == "camera":
            if res.camera is None:
                continue
            cam = sig.camera_fit | (sig.camera_select if sig.camera_select is not None
                                    else False)
            cam = cam & (res.camera_t <= t_end)
            out[name] = res.camera[cam]
        else:
            x = getattr(res, name)
            if x is None:
                continue
            cols = np.all(np.isfinite(x), axis=0)
            out[name] = x[rows][:, cols]
    return out


def _noise_levels(columns):
    from cornerlab.diagnosis.channels.whitening import robust_sigma

    out = {}
    for name, x in columns.items():
        if x.size == 0:
            continue
        s = np.array([robust_sigma(x[:, j]) for j in range(x.shape[1])])
        rms = np.sqrt(np.mean(x ** 2, axis=0))
        out[name] = np.maximum(np.maximum(s, FLOOR_FRACTION * rms.max()),
                               ABSOLUTE_FLOOR.get(name, 1e-12))
    return out


def _lag_one(x):
    x = x - x.mean()
    d = float(x @ x)
    return float(x[1:] @ x[:-1]) / d if d > 0 else 0.0


def refine_causes(runs, signals, belief, kept, linear_residuals, *, config=None,
                  progress=False) -> Refined:
    """Refine the kept causes' parameters together by replay (module docstring).

    kept: FittedEffect list (verified); linear_residuals: the replay residuals of the
    linear extended model (per run). Raises ReplayStopped (diagnose.py) when the
    replay of the linear model's window stops."""
    from scipy.optimize import least_squares

    from cornerlab.diagnosis.catalog import shows_in
    from cornerlab.diagnosis.diagnose import complete_replay
    from cornerlab.diagnosis.replay import replay_run, residuals

    config = config or RefineConfig()
    kept = list(kept)
    sizes = [len(f.params) for f in kept]
    x0 = np.concatenate([np.asarray(f.params, float) for f in kept]) if kept else np.zeros(0)
    channels = sorted({shows_in(f.candidate.effect, f.candidate.channel) for f in kept})
    linear = {f.candidate.key: np.asarray(f.params, float).copy() for f in kept}
    if x0.size == 0:
        return Refined(kept, linear, _model(belief, kept, x0, sizes), 0, 0.0, 0.0,
                       channels, True, "nothing to refine")
    windows = [truncated_run(r, config.window_seconds) for r in runs]
    t_end = [float(w.t[-1]) for w in windows]
    noise = {}
    for res, sig, te in zip(linear_residuals, signals, t_end, strict=True):
        for name, level in _noise_levels(_columns(res, sig, channels, te)).items():
            noise.setdefault(name, []).append(level)
    noise = {k: np.mean(v, axis=0) for k, v in noise.items()}

    lo = np.concatenate([_bound(f, "lower", -np.inf) for f in kept])
    hi = np.concatenate([_bound(f, "upper", np.inf) for f in kept])
    scale = np.concatenate([_scales(f) for f in kept])
    x0 = np.clip(x0, lo, hi)
    count = {"replays": 0}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(desc="refine by replay", unit="replay", leave=False)

    def fun(z):
        theta = z * scale
        model = _model(belief, kept, theta, sizes)
        parts = []
        for _run, win, sig, te in zip(runs, windows, signals, t_end, strict=True):
            rep = complete_replay(replay_run(win, model), sig.name)
            count["replays"] += 1
            if bar is not None:
                bar.update(1)
            cols = _columns(residuals(sig, rep), sig, channels, te)
            parts += [(cols[k] / noise[k]).ravel() for k in channels if k in cols and
                      k in noise]
        return np.concatenate(parts)

    z0 = x0 / scale
    f0 = fun(z0)
    cost0 = float(f0 @ f0)
    lo_z, hi_z = lo / scale, hi / scale
    # least_squares wants a strictly feasible start.
    eps = 1e-9 * np.maximum(1.0, np.abs(z0))
    z0 = np.where(np.isfinite(lo_z), np.maximum(z0, lo_z + eps), z0)
    z0 = np.where(np.isfinite(hi_z), np.minimum(z0, hi_z - eps), z0)
    # Two chord rounds: the Jacobian taken at the linear fit, then again where the first
    # round ended (the linear fit can be far: friction +100 % came out +175 %), so the
    # second round's steps and the uncertainty use the Jacobian at the answer.
    z, fz = z0, f0
    budgets = (config.max_iterations, config.max_iterations // 2)[:config.jacobian_rounds]
    for budget in budgets:
        jacobian = chord_jacobian(fun, z, fz, lo_z, hi_z, config.diff_step)
        sol = least_squares(fun, z, jac=jacobian, bounds=(lo_z, hi_z), max_nfev=budget,
                            method="trf", x_scale=1.0)
        if np.array_equal(sol.x, z):
            break  # no step taken: the Jacobian there is the one just used
        z = np.clip(sol.x, lo_z + eps, hi_z - eps)
        fz = sol.fun if np.array_equal(z, sol.x) else fun(z)
    if bar is not None:
        bar.close()
    theta = sol.x * scale
    r = sol.fun
    dof = max(r.size - theta.size, 1)
    chi2 = float(r @ r) / dof
    rho = min(max(_lag_one(r), 0.0), 0.99)
    inflation = (1.0 + rho) / (1.0 - rho)
    try:
        cov = np.linalg.pinv(sol.jac.T @ sol.jac) * chi2 * inflation
        se = np.sqrt(np.maximum(np.diag(cov), 0.0)) * scale
    except np.linalg.LinAlgError:
        se = np.full(theta.size, np.nan)
    refined, offset = [], 0
    for f, m in zip(kept, sizes, strict=True):
        refined.append(dc.replace(f, params=theta[offset:offset + m].copy(),
                                  stderr=se[offset:offset + m].copy()))
        offset += m
    return Refined(refined, linear, _model(belief, kept, theta, sizes), count["replays"],
                   cost0, float(r @ r), channels, bool(sol.success), str(sol.message))


def chord_jacobian(fun, z0, f0, lo, hi, step):
    """The replay residual's Jacobian by forward differences at the start, kept for every
    iteration (the chord method): n replays once instead of n per iteration. The replay
    responds almost linearly to the causes' parameters over a refinement's steps (the
    linear fit is already close), and a replay costs most of a second."""
    cache = {}

    def jac(z):
        if "J" not in cache:
            columns = []
            for i in range(len(z0)):
                h = step * max(1.0, abs(z0[i]))
                if z0[i] + h > hi[i]:
                    h = -h  # step inward at an upper bound
                z = z0.copy()
                z[i] += h
                columns.append((fun(z) - f0) / h)
            cache["J"] = np.column_stack(columns)
        return cache["J"]

    return jac


def _model(belief, kept, theta, sizes):
    model = belief.copy()
    offset = 0
    for f, m in zip(kept, sizes, strict=True):
        f.candidate.apply(model, np.asarray(theta[offset:offset + m], float))
        offset += m
    return model


def _bound(f, which, default):
    b = getattr(f.candidate, which, None)
    m = len(f.params)
    return np.full(m, default) if b is None else np.asarray(b, float).reshape(m)


def _scales(f):
    """Each parameter's scale: its linear value, or ten times its linear sigma."""
    p = np.abs(np.asarray(f.params, float))
    se = np.asarray(f.stderr, float)
    se = np.where(np.isfinite(se), se, 0.0)
    return np.maximum(np.maximum(p, 10 * se), 1e-9)


def report_entries(refined: Refined) -> dict:
    """report.json's refinement summary."""
    return {"replays": refined.replays, "channels": refined.channels,
            "cost_linear": refined.cost_linear, "cost_refined": refined.cost_refined,
            "converged": refined.converged, "message": refined.message}


def refine_in_diagnosis(core, runs, signals, belief, replay_all, *, config=None,
                        progress=False):
    """diagnose()'s one call: refine core.kept in place by replay; returns (extended
    model, its residuals on the whole runs, {cause key: linear params}, summary)."""
    refined = refine_causes(runs, signals, belief, core.kept, core.verified.residuals,
                            config=config, progress=progress)
    core.kept = refined.kept
    return refined.model, replay_all(refined.model), refined.linear, report_entries(refined)


# A cause the replay rejected with its linear values is refined (with the kept causes)
# and verified again when it has at most this many parameters (a large effect the
# linearization misjudges: a wide dead zone, doubled friction).
MAX_RESCUE_PARAMS = 4


def rescue_rejected(runs, signals, belief, verified, nominal_res, replay_all,
                    verification=None, *, config=None):
    """Causes the replay rejected at their linear values, refined by replay together with
    the kept ones and verified again; returns the new Verified (or the old one when no
    rescue passes). The verification's rules are unchanged: the refined extended model
    must beat the nominal one in the replay, each cause left out in turn."""
    from cornerlab.diagnosis.diagnose import ReplayStopped
    from cornerlab.diagnosis.verification import verify_by_replay

    rescue_config = dc.replace(config or RefineConfig(), jacobian_rounds=1)
    candidates = sorted((f for f, reason in verified.dropped
                         if reason.startswith("rejected by replay: gains")
                         and 0 < len(f.params) <= MAX_RESCUE_PARAMS),
                        key=lambda f: -f.bic_drop)
    for f in candidates:
        if any(k.candidate.key == f.candidate.key for k in verified.kept):
            continue
        try:
            # One chord round: enough to tell whether the cause passes the replay (the
            # causes finally named are refined again, in two rounds).
            refined = refine_causes(runs, signals, belief, verified.kept + [f],
                                    verified.residuals, config=rescue_config)
            again = verify_by_replay(runs, signals, belief, refined.kept, nominal_res,
                                     replay_all, verification)
        except ReplayStopped:
            continue
        if any(k.candidate.key == f.candidate.key for k in again.kept):
            dropped = [(d, r) for d, r in verified.dropped if d.candidate.key !=
                       f.candidate.key] + again.dropped
            verified = dc.replace(again, dropped=dropped)
    return verified
