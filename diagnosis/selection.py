"""Which effects the data need: forward selection with a penalty and a held-out check.

Per channel, starting from the belief (no effect), the candidate that lowers the
Bayesian information criterion most on the fitting samples,
    BIC = RSS + k ln N        (residuals whitened by the known noise level, so RSS is a
                               chi-square: a change far below the noise counts for nothing),
is added, all accepted candidates of the channel are refitted together (linear least
squares), and the step repeats. A candidate is accepted only if
  * it lowers BIC by more than `min_bic_drop` (strong evidence, not noise), and
  * it lowers the held-out residual (samples it was not fitted on) by at least
    `min_holdout_gain` of what is left: an effect that only explains noise in the
    fitting part does not survive the part it never saw.
So noise is not explained by inventing effects, and several causes are named where the
data need them.
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class SelectionConfig:
    min_bic_drop: float = 40.0
    # Relative drop of the held-out residual sum of squares where the candidate's
    # signature lies: 0.4 keeps model approximations (tens of % at most) from becoming
    # causes, while a real effect explains almost all of its own footprint.
    min_holdout_gain: float = 0.4
    max_effects_per_channel: int = 3
    # A further effect must explain at least this fraction of what the first explained
    # (BIC drops scale with the squared size of an effect).
    min_relative_bic: float = 0.01
    # False: the search ends at the first candidate that fails the held-out check. True:
    # that candidate is set aside and the next best tried; set-aside candidates return
    # after each acceptance. For channels where several effects share one footprint
    # (a gear's offset and its deflection, both seen by its link encoder): the offset
    # alone may clear less than min_holdout_gain of a joint whose deflection is still
    # unexplained, and pass once the deflection is in.
    retry_after_holdout_failure: bool = False


@dc.dataclass
class FittedEffect:
    candidate: object  # channels.Candidate
    params: np.ndarray
    stderr: np.ndarray
    bic_drop: float
    holdout_gain: float  # 1 - RMS_after / RMS_before on held-out samples of the channel


def _bic(rss, n, k):
    return rss + k * np.log(n)


def _solve(columns, r, mask):
    """Least squares on the masked rows; returns p, stderr, rss on mask, prediction."""
    X = np.hstack(columns) if columns else np.zeros((len(r), 0))
    if X.shape[1] == 0:
        return np.zeros(0), np.zeros(0), float(r[mask] @ r[mask]), np.zeros_like(r)
    A, b = X[mask], r[mask]
    p, *_ = np.linalg.lstsq(A, b, rcond=None)
    pred = X @ p
    res = b - A @ p
    rss = float(res @ res)
    dof = max(len(b) - X.shape[1], 1)
    try:
        cov = np.linalg.pinv(A.T @ A) * rss / dof
        stderr = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        stderr = np.full(X.shape[1], np.nan)
    return p, stderr, rss, pred


def select_in_channel(channel, candidates, config: SelectionConfig):
    """Forward selection in one channel. Returns (accepted FittedEffects, final residual)."""
    r_base = channel.residual
    fit, hold = channel.fit, ~channel.fit
    n_fit = int(fit.sum())
    if n_fit < 10:
        return [], r_base, []
    accepted = []  # candidates

    nuisance = [] if channel.nuisance is None else [channel.nuisance]
    k_nuisance = sum(x.shape[1] for x in nuisance)

    def evaluate(chosen, delay_candidate):
        """Fit nuisance + chosen; p and se are returned without the nuisance entries."""
        r = r_base if delay_candidate is None else r_base - delay_candidate.X[:, 0]
        columns = nuisance + [c.X for c in chosen]
        p, se, rss, pred = _solve(columns, r, fit)
        k = sum(c.X.shape[1] for c in chosen) + (1 if delay_candidate is not None else 0)
        res = r - pred
        return p[k_nuisance:], se[k_nuisance:], rss, k, res

    delay_choice = None
    _, _, rss0, k0, res0 = evaluate([], None)
    current_bic = _bic(rss0, n_fit, k0)
    current_res = res0
    first_drop = None
    log = []
    set_aside = []  # failed the held-out check since the last acceptance
    while len([c for c in accepted]) + (delay_choice is not None) < config.max_effects_per_channel:
        best = None
        for cand in candidates:
            if cand in accepted or (cand is delay_choice) or any(cand is c for c in set_aside):
                continue
            if cand.effect == "delay":
                if delay_choice is not None:
                    continue
                p, se, rss, k, res = evaluate(accepted, cand)
            else:
                p, se, rss, k, res = evaluate(accepted + [cand], delay_choice)
            bic = _bic(rss, n_fit, k)
            if best is None or bic < best[0]:
                best = (bic, cand, res)
        if best is None:
            break
        bic, cand, res_new = best
        drop = current_bic - bic
        # Held-out gain where the candidate speaks (rows its signature really touches),
        # so a joint's effect is not diluted by unexplained structure on other joints.
        support = _support(cand) & hold
        before = float(current_res[support] @ current_res[support])
        after = float(res_new[support] @ res_new[support])
        gain = 1.0 - after / before if before > 0 else 0.0
        log.append((cand.key, drop, gain))
        if first_drop is None:
            first_drop = drop
        if drop < config.min_bic_drop or drop < config.min_relative_bic * first_drop:
            break
        if gain < config.min_holdout_gain:
            if config.retry_after_holdout_failure:
                set_aside.append(cand)
                continue
            break
        if cand.effect == "delay":
            delay_choice = cand
        else:
            accepted.append(cand)
        set_aside = []
        current_bic, current_res = bic, res_new

    # Final joint fit of everything accepted, and each effect's own contribution.
    p, se, rss, k, res = evaluate(accepted, delay_choice)
    effects = []
    offset = 0
    for cand in accepted:
        m = cand.X.shape[1]
        effects.append(FittedEffect(cand, p[offset:offset + m], se[offset:offset + m],
                                    *_contribution(evaluate, accepted, delay_choice, cand,
                                                   n_fit, hold)))
        offset += m
    if delay_choice is not None:
        effects.insert(0, FittedEffect(delay_choice, np.array([float(delay_choice.extra_delay)]),
                                       np.array([0.0]), *_contribution(
                                           evaluate, accepted, delay_choice, delay_choice,
                                           n_fit, hold)))
    return effects, res, log


def _support(cand, fraction=0.1):
    """Rows where the candidate's signature is at least `fraction` of its largest value."""
    mag = np.abs(cand.X)
    return np.any(mag >= fraction * np.maximum(mag.max(axis=0), 1e-300), axis=1)


def _contribution(evaluate, accepted, delay_choice, cand, n_fit, hold):
    """BIC drop and held-out gain of `cand` against the model without it."""
    with_all = evaluate(accepted, delay_choice)
    if cand is delay_choice:
        without = evaluate(accepted, None)
    else:
        without = evaluate([c for c in accepted if c is not cand], delay_choice)
    bic_with = _bic(with_all[2], n_fit, with_all[3])
    bic_without = _bic(without[2], n_fit, without[3])
    hw, hwo = with_all[4][hold], without[4][hold]
    gain = 1.0 - np.sqrt((hw @ hw) / (hwo @ hwo)) if hold.any() and hwo @ hwo > 0 else 0.0
    return float(bic_without - bic_with), float(gain)
