"""Which effects the data need: bounded fits, forward selection, aliases and rejections.

Per channel, starting from the belief (no effect), the candidate that lowers the
Bayesian information criterion most on the fitting rows,
    BIC = RSS + k ln N        (residuals whitened by the known noise level, so RSS is a
                               chi-square: a change far below the noise counts for nothing),
is added, all accepted candidates of the channel are refitted together, and the step
repeats. Three rules keep the names honest:

  * admissible only: every fit is bounded (scipy.optimize.lsq_linear) by the catalog's
    bounds on the resulting model (dead zone >= 0, stiffness > 0, friction >= 0, ...).
    A candidate whose unbounded fit needs an impossible value (beyond `bound_sigmas`
    standard errors) and loses its evidence under the bound is *rejected*, with the
    reason ("needs backlash < 0"), not named;
  * selection on other rows: a candidate is accepted only if it also removes at least
    `min_holdout_gain` of the structure (the residual above the noise) on the channel's
    selection rows (an inner split of the fitting data, never used to fit) where its
    signature lies;
  * aliases: candidates whose fits are as good as the best one within noise
    (BIC within max(alias_min_chi2, alias_fraction x the drop)) form an alias group;
    the one the catalog's prior prefers is named, the group is reported with the
    experiment that would separate them (catalog `separated_by`).
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class SelectionConfig:
    min_bic_drop: float = 40.0
    # Share of the selection rows' structure (whitened RSS above the noise's) where the
    # candidate's signature lies that it removes (explained_share): 0.4 keeps model
    # approximations (tens of % at most) from becoming causes, while a real effect
    # explains almost all of its own footprint.
    min_holdout_gain: float = 0.4
    max_effects_per_channel: int = 3
    # A further effect must explain at least this fraction of what the first explained
    # (BIC drops scale with the squared size of an effect).
    min_relative_bic: float = 0.01
    # False: the search ends at the first candidate that fails the selection check. True:
    # that candidate is set aside and the next best tried; set-aside candidates return
    # after each acceptance (channels where several effects share one footprint: a
    # gear's offset and its deflection, both seen by its link encoder).
    retry_after_holdout_failure: bool = False
    # Alias groups: BIC within max(alias_min_chi2, alias_fraction * drop) of the
    # best candidate's (a chi-square of 10 is a 3-sigma difference for one parameter; the
    # fraction allows for the linearization's error of very large effects: an elastic
    # joint-2 gear beats an offset by ~0.4 % of its drop, a chi-square of ~9000).
    alias_min_chi2: float = 10.0
    alias_fraction: float = 1e-4
    # ... or within this many standard errors of the RSS difference of the two fits
    # (a Vuong-type test for non-nested models: their per-row squared residuals differ
    # by noise, with the rows' serial correlation counted).
    alias_sigmas: float = 2.0
    # An unbounded estimate beyond its bound by more than this many standard errors is
    # "needing an impossible value".
    bound_sigmas: float = 2.0
    # (channel, key) of candidates not tried (those the replay rejected in an earlier
    # round). Per channel: a cause whose torque-log fit the replay rejected may still be
    # tried through the closed loop, where its signature is another (the encoders').
    exclude: frozenset = frozenset()
    # A catalog effect is a constant of the robot: fitted on the earlier and on the later
    # half of the fitting rows it must leave the same footprint. One whose footprint
    # changes between the halves by more than `constant_change` of its size, and by more
    # than `constant_sigmas` standard errors, is not named (`constant_over_run`; not with
    # retry_after_holdout_failure, where candidates come in pairs).
    constant_change: float = 0.5
    constant_sigmas: float = 4.0


@dc.dataclass
class FittedEffect:
    candidate: object  # channels.Candidate
    params: np.ndarray
    stderr: np.ndarray
    bic_drop: float
    holdout_gain: float  # 1 - RMS_after / RMS_before on the selection rows of the channel


@dc.dataclass
class ChannelSelection:
    effects: list  # FittedEffect, accepted
    residual: np.ndarray  # whitened residual after the accepted effects
    log: list  # (key, bic drop, selection gain)
    aliases: list = dc.field(default_factory=list)  # [{"members": [cand], "preferred": cand}]
    rejected: list = dc.field(default_factory=list)  # [{"candidate", "reason"}]


def _bic(rss, n, k):
    return rss + k * np.log(n)


def lead_uncertainty(res_a, res_b) -> float:
    """Standard error of RSS(a) - RSS(b) for two fits of the same whitened rows (Vuong's
    non-nested comparison): d_i = a_i^2 - b_i^2, Var(sum d) = n var(d) (1 + rho) / (1 - rho)
    with rho the lag-one correlation of d (a residual's structure is smooth in time:
    fewer independent rows than rows)."""
    d = np.asarray(res_a, float) ** 2 - np.asarray(res_b, float) ** 2
    n = len(d)
    if n < 3:
        return 0.0
    dc_ = d - d.mean()
    var = float(dc_ @ dc_) / n
    rho = float(dc_[1:] @ dc_[:-1]) / float(dc_ @ dc_) if var > 0 else 0.0
    rho = min(max(rho, 0.0), 0.99)
    return float(np.sqrt(n * var * (1 + rho) / (1 - rho)))


def bounded_lstsq(A, b, lower, upper):
    """min |A p - b| with lower <= p <= upper; returns (p, stderr, unbounded p).

    The unbounded optimum is the answer when it is admissible (a convex problem);
    otherwise scipy's bounded least squares. stderr from the unbounded normal equations
    (the curvature does not depend on the bound)."""
    from scipy.optimize import lsq_linear

    p_free, *_ = np.linalg.lstsq(A, b, rcond=None)
    p = p_free
    if np.any(p_free < lower) or np.any(p_free > upper):
        x0 = np.clip(p_free, lower, upper)
        p = lsq_linear(A, b, bounds=(lower, upper), method="bvls", max_iter=200).x
        p = np.clip(p, lower, upper) if np.all(np.isfinite(p)) else x0
    res = b - A @ p
    dof = max(len(b) - A.shape[1], 1)
    rss_free = float(np.sum((b - A @ p_free) ** 2))
    cov = np.linalg.pinv(A.T @ A) * rss_free / dof
    stderr = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return p, stderr, p_free, float(res @ res)


def serial_stderr(A, e, sample, ols_stderr):
    """Standard errors of a least-squares fit that count the residual's serial
    correlation: the Newey-West (Bartlett-kernel) sandwich over the per-sample scores
    g_t = sum over the sample's rows of A_row e_row,

        cov = (A'A)^-1 [S_0 + sum_l (1 - l/(L+1)) (S_l + S_l')] (A'A)^-1,
        S_l = sum_t g_t g_{t-l}',

    with Andrews' (1991) AR(1) plug-in bandwidth L = 1.1447 (alpha T)^(1/3), alpha =
    4 rho^2 / ((1 - rho)^2 (1 + rho)^2), rho the scores' lag-one correlation (pairs l
    samples apart in time only: the fit's blocks leave gaps). A model's misfit is smooth
    in time, so the i.i.d. formula (`ols_stderr`) counts more independent rows than there
    are; the larger of the two is returned (never below the i.i.d. figure)."""
    A, e = np.asarray(A, float), np.asarray(e, float)
    if A.shape[0] <= A.shape[1] or A.shape[1] == 0:
        return np.asarray(ols_stderr, float)
    first = int(sample.min())
    T = int(sample.max()) - first + 1
    g = np.zeros((T, A.shape[1]))
    np.add.at(g, sample - first, A * e[:, None])
    used = np.zeros(T, bool)
    used[sample - first] = True
    num = float(np.sum(g[1:] * g[:-1]))
    den = float(np.sum(g * g))
    rho = min(max(num / den, 0.0), 0.97) if den > 0 else 0.0
    alpha = 4 * rho ** 2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    lags = int(min(np.floor(1.1447 * (alpha * used.sum()) ** (1 / 3)), used.sum() // 4))
    S = g.T @ g
    for lag in range(1, lags + 1):
        S_l = g[lag:].T @ g[:-lag]
        S += (1 - lag / (lags + 1)) * (S_l + S_l.T)
    bread = np.linalg.pinv(A.T @ A)
    cov = bread @ S @ bread
    hac = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return np.maximum(hac, np.asarray(ols_stderr, float))


def _solve(columns, bounds, r, mask):
    """Bounded least squares on the masked rows: p, stderr, rss on mask, prediction, p_free."""
    if not columns:
        return (np.zeros(0), np.zeros(0), float(r[mask] @ r[mask]), np.zeros_like(r),
                np.zeros(0))
    X = np.hstack(columns)
    lower = np.concatenate([b[0] for b in bounds])
    upper = np.concatenate([b[1] for b in bounds])
    p, stderr, p_free, rss = bounded_lstsq(X[mask], r[mask], lower, upper)
    return p, stderr, rss, X @ p, p_free


def _bounds(cand):
    k = cand.X.shape[1]
    lower = cand.lower if cand.lower is not None else np.full(k, -np.inf)
    upper = cand.upper if cand.upper is not None else np.full(k, np.inf)
    return np.asarray(lower, float), np.asarray(upper, float)


def select_in_channel(channel, candidates, config: SelectionConfig):
    """Forward selection in one channel. Returns (accepted FittedEffects, final residual,
    log); select_channel gives the aliases and rejections too."""
    out = select_channel(channel, candidates, config)
    return out.effects, out.residual, out.log


def select_channel(channel, candidates, config: SelectionConfig) -> ChannelSelection:
    from cornerlab.diagnosis.catalog import entry

    r_base = channel.residual
    fit = channel.fit
    select = channel.select if channel.select is not None else ~channel.fit
    n_fit = int(fit.sum())
    if n_fit < 10:
        return ChannelSelection([], r_base, [])
    candidates = [c for c in candidates if (c.channel, c.key) not in config.exclude]
    nuisance = [] if channel.nuisance is None else [channel.nuisance]
    nuisance_bounds = [(np.full(x.shape[1], -np.inf), np.full(x.shape[1], np.inf))
                       for x in nuisance]
    k_nuisance = sum(x.shape[1] for x in nuisance)

    def target(delay_candidate):
        """The residual the effects are fitted to: a dead time is a shift, not a column."""
        return r_base if delay_candidate is None else r_base - delay_candidate.X[:, 0]

    def evaluate(chosen, delay_candidate, serial=False):
        """Fit nuisance + chosen; p, se and p_free are returned without the nuisance.
        serial: se counts the residual's serial correlation (`serial_stderr`) and the
        estimate's spread between parts of the run (`block_jackknife_stderr`)."""
        r = target(delay_candidate)
        columns = nuisance + [c.X for c in chosen]
        p, se, rss, pred, p_free = _solve(columns, nuisance_bounds + [_bounds(c) for c in chosen],
                                          r, fit)
        if serial and columns:
            rows = np.flatnonzero(fit)
            A, sample = np.hstack(columns)[rows], rows // channel.columns
            se = serial_stderr(A, (r - pred)[rows], sample, se)
            se = np.maximum(se, block_jackknife_stderr(A, r[rows], sample))
        k = sum(c.X.shape[1] for c in chosen) + (1 if delay_candidate is not None else 0)
        return p[k_nuisance:], se[k_nuisance:], rss, k, r - pred, p_free[k_nuisance:]

    accepted, delay_choice = [], None
    _, _, rss0, k0, res0, _ = evaluate([], None)
    current_bic, current_res = _bic(rss0, n_fit, k0), res0
    first_drop = None
    log, aliases, rejected, set_aside = [], [], {}, []
    taken = set()  # keys accepted or absorbed into an alias group
    while len(accepted) + (delay_choice is not None) < config.max_effects_per_channel:
        trials = []
        for cand in candidates:
            if cand.key in taken or any(cand is c for c in set_aside):
                continue
            if cand.effect == "delay":
                if delay_choice is not None:
                    continue
                p, se, rss, k, res, p_free = evaluate(accepted, cand)
            else:
                p, se, rss, k, res, p_free = evaluate(accepted + [cand], delay_choice)
            trials.append((_bic(rss, n_fit, k), cand, res, rss, p, se, p_free))
        if not trials:
            break
        trials.sort(key=lambda t: t[0])
        # Rejections: the unbounded fit would have been evidence, the bound removes it.
        for bic, cand, _res, _rss, _p, se, p_free in trials:
            words = _violation(cand, p_free[-cand.X.shape[1]:], se[-cand.X.shape[1]:],
                               config.bound_sigmas)
            if words and cand.key not in rejected and cand.key not in taken:
                free_bic = _bic_unbounded(evaluate, accepted, delay_choice, cand, n_fit)
                if current_bic - free_bic >= config.min_bic_drop and \
                        bic - free_bic >= config.min_bic_drop:
                    value = p_free[-cand.X.shape[1]:]
                    rejected[cand.key] = {
                        "candidate": cand,
                        "reason": f"rejected: needs {words} (unbounded fit "
                                  + ", ".join(f"{n} = {v:.3g}" for n, v in
                                              zip(cand.param_names, value, strict=True))
                                  + ")"}
        bic, cand, res_new = trials[0][:3]
        drop = current_bic - bic
        # Alias group: equally good within noise; the catalog's prior names one.
        tol = max(config.alias_min_chi2, config.alias_fraction * max(drop, 0.0))
        # (Delay hypotheses are one scan of a single parameter, never aliases.)
        # Compared by BIC, not RSS: a many-parameter candidate (a link's ten inertial
        # parameters) fits the noise a little better than a two-parameter one of the same
        # form (a balancer's A sin q + B cos q) and must not win the comparison by it.
        # A trial also joins when the best one's lead is within twice its own sampling
        # error (`lead_uncertainty`: two non-nested fits of the same rows).
        group = [] if cand.effect == "delay" else [
            t for t in trials if t[1].effect != "delay" and (
                t[0] - trials[0][0] <= tol or t[0] - trials[0][0] <= config.alias_sigmas
                * lead_uncertainty(t[2][fit], res_new[fit]))]
        # Two forms of one effect on one joint (friction's four levels and its scale)
        # share a key: the better fit stands for it, they are not aliases.
        best_of_key = {}
        for t in group:
            if t[1].key not in best_of_key or t[0] < best_of_key[t[1].key][0]:
                best_of_key[t[1].key] = t
        group = list(best_of_key.values())
        if len(group) > 1 and drop >= config.min_bic_drop:
            pick = max(group, key=lambda t: (entry(t[1].effect).prior, -t[0]))
            bic, cand, res_new = pick[:3]
            drop = current_bic - bic
        # Selection gain where the candidate speaks (rows its signature really touches),
        # so a joint's effect is not diluted by unexplained structure on other joints.
        support = _support(cand) & select
        gain = explained_share(current_res[support], res_new[support])
        log.append((cand.key, float(drop), float(gain)))
        if first_drop is None:
            first_drop = drop
        if drop < config.min_bic_drop or drop < config.min_relative_bic * first_drop:
            break
        if gain < config.min_holdout_gain:
            if config.retry_after_holdout_failure:
                pair = _pair(evaluate, accepted, delay_choice, cand, candidates, taken,
                             current_bic, current_res, select, n_fit, config)
                if pair is not None:
                    accepted.extend(pair[0])
                    taken.update(c.key for c in pair[0])
                    log.append(("+".join(c.key for c in pair[0]), pair[1], pair[2]))
                    set_aside = []
                    current_bic, current_res = pair[3], pair[4]
                    continue
                set_aside.append(cand)
                continue
            break
        # Only where candidates stand alone: where several effects share one footprint
        # (retry_after_holdout_failure: a gear's offset and its deflection on its link
        # encoder), a candidate fitted before its partner carries the partner's footprint,
        # which is another size in each half as the torque is.
        if cand.effect != "delay" and not config.retry_after_holdout_failure:
            halves = constant_over_run(nuisance + [c.X for c in accepted], cand.X,
                                       target(delay_choice), fit, channel.columns)
            if halves is not None and not is_constant(halves, config):
                rejected[cand.key] = {"candidate": cand, "reason": _drift_words(halves)}
                taken.add(cand.key)
                continue
        if cand.effect == "delay":
            delay_choice = cand
        else:
            accepted.append(cand)
        if len(group) > 1:
            aliases.append({"members": [t[1] for t in group], "preferred": cand})
            taken.update(t[1].key for t in group)
        taken.add(cand.key)
        set_aside = []
        current_bic, current_res = bic, res_new

    effects = final_fit(evaluate, accepted, delay_choice, n_fit, select)
    res = evaluate(accepted, delay_choice)[4]
    named = {f.candidate.key for f in effects}
    return ChannelSelection(effects, res, log, aliases,
                            [v for k, v in rejected.items() if k not in named])


def _pair(evaluate, accepted, delay_choice, cand, candidates, taken, current_bic,
          current_res, select, n_fit, config):
    """A candidate that fails the selection check alone may pass with a partner on the
    same joint (a gear's offset and its compliance: under bounds the compliance alone
    cannot stand in for the offset, and the offset alone leaves the deflection). The
    best partner by BIC; both accepted when the pair clears both checks. Returns
    (pair, drop, gain, bic, residual) or None."""
    best = None
    for other in candidates:
        if other is cand or other.key in taken or other.joint != cand.joint \
                or other.joint is None or other.effect == "delay":
            continue
        _, _, rss, k, res, _ = evaluate(accepted + [cand, other], delay_choice)
        bic = _bic(rss, n_fit, k)
        if best is None or bic < best[0]:
            best = (bic, other, res)
    if best is None:
        return None
    bic, other, res = best
    drop = current_bic - bic
    support = (_support(cand) | _support(other)) & select
    gain = explained_share(current_res[support], res[support])
    if drop < 2 * config.min_bic_drop or gain < config.min_holdout_gain:
        return None
    return [cand, other], float(drop), float(gain), bic, res


def constant_over_run(others, X, r, fit, columns_per_sample):
    """The size of a candidate's footprint on the earlier and on the later half of the
    fitting rows in time. The candidate (columns X, fitted with the `others` columns on
    every fitting row) leaves the footprint u = X p; u's scale is fitted again, with the
    others, on each half. Returns None where a half cannot determine it, else
    {"early", "late": the two scales (1: the whole-run size); "change": |early - late| /
    their mean; "sigmas": |early - late| in standard errors (serial correlation counted)}
    (`is_constant` judges it).

    A constant effect is as large in both halves within noise; a drift that a constant
    form absorbs (a torque sensor's offset warming up, fitted as a friction or a static
    torque) is smaller in one half than in the other.

    The halves are taken by direction: the rows where u > 0, those where u < 0 and
    those where u = 0 are each split at their own middle sample (`_halves_by_sign`).
    Where the footprint changes sign often (a sine, a square) that is the run's two
    halves in time. Where it does not (a constant-velocity run goes out, then back), a
    split in time alone would also be a split by direction, and a form that fits one
    direction better than the other (an asymmetric friction fitted by a symmetric law)
    would look like a drift."""
    rows = np.flatnonzero(fit)
    sample = rows // columns_per_sample
    if len(np.unique(sample)) < 2 * JACKKNIFE_MIN_BLOCK_SAMPLES:
        return None
    full = np.hstack(list(others) + [X])[rows]
    p, _, rank, _ = np.linalg.lstsq(full, r[rows], rcond=None)
    if rank < full.shape[1]:
        return None
    footprint = X[rows] @ p[-X.shape[1]:]
    design = np.column_stack([full[:, :full.shape[1] - X.shape[1]], footprint])
    early = _halves_by_sign(footprint, sample)
    scales = []
    for part in (early, ~early):
        A, b = design[part], r[rows][part]
        q, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
        if A.shape[0] <= A.shape[1] or rank < A.shape[1]:
            return None
        e = b - A @ q
        ols = np.sqrt(max(float(np.linalg.pinv(A.T @ A)[-1, -1]), 0.0)
                      * float(e @ e) / (A.shape[0] - A.shape[1]))
        se = serial_stderr(A, e, sample[part], np.full(A.shape[1], ols))[-1]
        scales.append((float(q[-1]), float(se)))
    (early, se_early), (late, se_late) = scales
    mean = 0.5 * abs(early + late)
    change = abs(early - late) / mean if mean > 0 else np.inf
    spread = np.hypot(se_early, se_late)
    sigmas = abs(early - late) / spread if spread > 0 else np.inf
    return {"early": early, "late": late, "change": change, "sigmas": sigmas}


def _halves_by_sign(u, sample):
    """Rows in the earlier half (True) or the later half: the earlier half of the rows
    where u > 0 (by sample, in time order), of those where u < 0 and of those where
    u = 0, so each half sees both directions of motion as often as the run does."""
    early = np.zeros(len(u), bool)
    for group in (u > 0, u < 0, u == 0):
        s = sample[group]
        if s.size:
            early[group] = s < s[len(s) // 2]
    return early


def is_constant(halves, config: SelectionConfig) -> bool:
    """False when the halves' sizes are both far apart and beyond their noise."""
    return not (halves["change"] > config.constant_change
                and halves["sigmas"] > config.constant_sigmas)


def _drift_words(halves):
    return (f"rejected: not constant over the run: its footprint is {halves['early']:.2f} "
            f"then {halves['late']:.2f} of its whole-run size on the earlier and the later "
            f"half of the fitting rows ({halves['change']:.0%} apart, "
            f"{halves['sigmas']:.1f} standard errors)")


def explained_share(before, after):
    """The share of the selection rows' structure (their whitened RSS above the noise's,
    one per row) that a candidate removes, at most 1.

    A real effect removes its own footprint, not the measurement noise on those rows: on
    a joint whose torque noise is as large as the effect (axis 2 of an IRB 1600 log) the
    plain RSS share of a right friction change is ~0.3, while a model approximation
    (structure the candidate only partly matches) stays at its own share either way."""
    before_rss, after_rss = float(before @ before), float(after @ after)
    structure = before_rss - before.size
    if before_rss <= 0 or structure <= 0:
        return 0.0
    return float(min((before_rss - after_rss) / structure, 1.0))


# Contiguous blocks of a run left out in turn by the jackknife (block_jackknife_stderr), and
# the fewest samples a block may hold.
JACKKNIFE_BLOCKS = 10
JACKKNIFE_MIN_BLOCK_SAMPLES = 20


def block_jackknife_stderr(A, b, sample, blocks=JACKKNIFE_BLOCKS):
    """Delete-one-block jackknife standard errors of the least-squares fit A p = b: the
    rows are cut into `blocks` contiguous spans of time (by `sample`), each left out in
    turn, var = (G - 1) / G sum_g (p_g - mean p)^2 (Kuensch 1989).

    It counts what the sandwich cannot: a form that only approximates its truth (a dead
    zone for a gap crossed at a finite speed, a linearized closed loop) fits each part of
    the run to a different value, and that spread, not the noise, is the uncertainty.
    Zeros where the run is too short to cut (fewer than JACKKNIFE_MIN_BLOCK_SAMPLES
    samples a block) or a block leaves a column without rows."""
    A, b, sample = np.asarray(A, float), np.asarray(b, float), np.asarray(sample)
    k = A.shape[1]
    samples = np.unique(sample)
    G = int(min(blocks, len(samples) // JACKKNIFE_MIN_BLOCK_SAMPLES))
    if G < 3 or A.shape[0] <= k:
        return np.zeros(k)
    edges = samples[np.linspace(0, len(samples), G + 1).astype(int)[1:-1]]
    block = np.searchsorted(edges, sample, side="right")
    estimates = []
    for g in range(G):
        keep = block != g
        p_g, _, rank, _ = np.linalg.lstsq(A[keep], b[keep], rcond=None)
        if rank < k:
            return np.zeros(k)
        estimates.append(p_g)
    estimates = np.array(estimates)
    spread = estimates - estimates.mean(axis=0)
    return np.sqrt((G - 1) / G * np.sum(spread ** 2, axis=0))


def final_fit(evaluate, accepted, delay_choice, n_fit, select):
    """The joint fit of everything accepted, and each effect's own contribution; the
    reported uncertainties count the residual's serial correlation and how the estimate
    moves between parts of the run (the larger of the sandwich and the block jackknife)."""
    p, se, *_ = evaluate(accepted, delay_choice, serial=True)
    effects, offset = [], 0
    for cand in accepted:
        m = cand.X.shape[1]
        effects.append(FittedEffect(cand, p[offset:offset + m], se[offset:offset + m],
                                    *_contribution(evaluate, accepted, delay_choice, cand,
                                                   n_fit, select)))
        offset += m
    if delay_choice is not None:
        effects.insert(0, FittedEffect(delay_choice, np.array([float(delay_choice.extra_delay)]),
                                       np.array([0.0]), *_contribution(
                                           evaluate, accepted, delay_choice, delay_choice,
                                           n_fit, select)))
    return effects


def _violation(cand, p_free, se, sigmas):
    """Words for the bound an unbounded estimate violates by more than `sigmas` se."""
    lower, upper = _bounds(cand)
    for i, value in enumerate(p_free):
        margin = sigmas * (se[i] if np.isfinite(se[i]) else 0.0)
        if value < lower[i] - margin or value > upper[i] + margin:
            if i < len(cand.bound_words):
                return cand.bound_words[i]
            side = "<" if value < lower[i] else ">"
            return f"{cand.param_names[i]} {side} its admissible bound"
    return ""


def _bic_unbounded(evaluate, accepted, delay_choice, cand, n_fit):
    """BIC of the fit with `cand`'s bounds lifted (the evidence an impossible value buys)."""
    free = dc.replace(cand, lower=None, upper=None)
    _, _, rss, k, _, _ = evaluate(accepted + [free], delay_choice)
    return _bic(rss, n_fit, k)


def _support(cand, fraction=0.1):
    """Rows where the candidate's signature is at least `fraction` of its largest value."""
    mag = np.abs(cand.X)
    return np.any(mag >= fraction * np.maximum(mag.max(axis=0), 1e-300), axis=1)


def _contribution(evaluate, accepted, delay_choice, cand, n_fit, select):
    """BIC drop and selection-rows gain of `cand` against the model without it."""
    with_all = evaluate(accepted, delay_choice)
    if cand is delay_choice:
        without = evaluate(accepted, None)
    else:
        without = evaluate([c for c in accepted if c is not cand], delay_choice)
    bic_with = _bic(with_all[2], n_fit, with_all[3])
    bic_without = _bic(without[2], n_fit, without[3])
    hw, hwo = with_all[4][select], without[4][select]
    gain = 1.0 - np.sqrt((hw @ hw) / (hwo @ hwo)) if select.any() and hwo @ hwo > 0 else 0.0
    return float(bic_without - bic_with), float(gain)
