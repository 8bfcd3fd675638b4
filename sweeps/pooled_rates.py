"""Issue 11's detection goals pooled over sweeps of several seeds, with 95 % intervals.

One 300-case sweep measures a rate to a few points: seeds of the same code have scattered
by up to ten points around the goals. Pooled over seeds, the rate and its interval say
whether the diagnosis meets a goal, not whether one draw of cases did. Counts are each
sweep's rates times their cases (the summary's `*_cases`); intervals are Wilson score
intervals. benchmarks/pool_detection_sweeps.py reads the sweeps' results files, checks they
ran the same code, and writes the pooled file.
"""

import math

# (label, per_form key or None for every case, rate key, cases key, goal, "at least"/"at most")
GOALS = (
    ("catalog forms detected", "catalog", "detection_rate", "detection_cases", 0.95, "at least"),
    ("independent truths detected", "independent", "detection_rate", "detection_cases", 0.85,
     "at least"),
    ("out-of-catalog effects flagged, not misnamed", "outside", "unexplained_flag_rate",
     "outside_cases", 0.90, "at least"),
    ("null runs with a cause named (false positives)", "null", "false_positive_rate",
     "null_cases", 0.05, "at most"),
    ("magnitudes within 2σ (calibration)", None, "calibration", "calibration_cases", 0.90,
     "at least"),
)
Z_95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (successes of n)."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def count(rate, cases, where: str) -> int:
    """The successes behind a rate of `cases` (a file's rates are counts over cases)."""
    if not cases:
        return 0
    k = rate * cases
    if abs(k - round(k)) > 1e-6:
        raise ValueError(f"{where}: rate {rate} of {cases} cases is not a whole count")
    return round(k)


def pool(documents: dict[int, dict]) -> dict:
    """Pooled goals of the seeds' results documents ({seed: document})."""
    rows = []
    for label, form, rate_key, cases_key, goal, sense in GOALS:
        per_seed, k_total, n_total = {}, 0, 0
        for seed, doc in documents.items():
            sweep = doc["results"]["sweep"]
            source = sweep if form is None else sweep["per_form"].get(form, {})
            n = int(source.get(cases_key) or 0)
            rate = source.get(rate_key)
            k = count(rate, n, f"seed {seed}, {label}") if n and rate is not None else 0
            per_seed[str(seed)] = {"rate": k / n if n else None, "successes": k, "cases": n}
            k_total, n_total = k_total + k, n_total + n
        low, high = wilson_interval(k_total, n_total)
        rate = k_total / n_total if n_total else math.nan
        met = rate >= goal if sense == "at least" else rate <= goal
        surely = low >= goal if sense == "at least" else high <= goal
        rows.append({"goal_name": label, "goal": goal, "sense": sense, "per_seed": per_seed,
                     "successes": k_total, "cases": n_total, "rate": rate,
                     "interval_95": [low, high], "met": bool(met),
                     "met_with_95_confidence": bool(surely)})
    walls = {str(s): d["results"]["sweep"].get("wall_seconds") for s, d in documents.items()}
    return {"seeds": list(documents), "goals": rows, "per_effect": pool_effects(documents),
            "wall_seconds": walls,
            "cases": {str(s): d["results"]["sweep"]["cases"] for s, d in documents.items()},
            "commits": {str(s): d["code"]["commit"] for s, d in documents.items()}}


# Per truth: (pooled key, rate key, cases key) of each summary's per_effect entry.
EFFECT_RATES = (("detected", "detection_rate", "detection_cases"),
                ("flagged", "unexplained_flag_rate", "outside_cases"),
                ("within_2_sigma", "calibration", "calibration_cases"))


def pool_effects(documents: dict[int, dict]) -> dict:
    """{truth: {form, detected, flagged, within_2_sigma: [successes, cases]}} over the seeds
    (the summaries' per_effect), so a goal's misses can be read truth by truth."""
    from cornerlab.truths.library import FORMS, NULL

    out = {}
    for seed, doc in documents.items():
        for name, rates in doc["results"]["sweep"].get("per_effect", {}).items():
            form = "null" if name == NULL else FORMS[name].form if name in FORMS else "?"
            row = out.setdefault(name, {"form": form, **{k: [0, 0] for k, _, _ in
                                                          EFFECT_RATES}})
            for key, rate_key, cases_key in EFFECT_RATES:
                n, rate = int(rates.get(cases_key) or 0), rates.get(rate_key)
                if n and rate is not None:
                    row[key][0] += count(rate, n, f"seed {seed}, {name}, {key}")
                    row[key][1] += n
    return dict(sorted(out.items(), key=lambda item: (item[1]["form"], item[0])))
