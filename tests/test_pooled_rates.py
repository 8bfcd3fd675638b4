"""Issue 11's goals pooled over seeds (sweeps/pooled_rates.py): counts, intervals, verdicts."""

import math

import pytest

from cornerlab.sweeps.pooled_rates import count, pool, wilson_interval


@pytest.mark.parametrize("k,n", [(0, 10), (5, 10), (10, 10), (93, 94), (552, 600), (3, 180)])
def test_wilson_interval_equals_scipys(k, n):
    """An independent implementation: scipy's binomtest(...).proportion_ci('wilson')."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    low, high = wilson_interval(k, n)
    assert low == pytest.approx(ci.low, abs=1e-12)
    assert high == pytest.approx(ci.high, abs=1e-12)


def test_wilson_interval_closed_forms():
    z2 = 1.959963984540054 ** 2
    assert wilson_interval(0, 10) == pytest.approx((0.0, z2 / (10 + z2)), abs=1e-15)
    low, high = wilson_interval(5, 10)
    assert (low + high) / 2 == pytest.approx(0.5, abs=1e-15)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_a_rate_that_is_no_whole_count_is_refused():
    assert count(0.95, 20, "x") == 19
    assert count(1 / 3, 3, "x") == 1
    with pytest.raises(ValueError, match="seed 4.*not a whole count"):
        count(0.951, 20, "seed 4, catalog")


def _document(seed, catalog, independent, outside, null_fp, calibration, wall):
    """A results document as detection_sweep.py writes it: each entry (rate, cases)."""
    def form(rate_key, cases_key, value):
        return {rate_key: value[0], cases_key: value[1]}

    return {"code": {"commit": f"c{seed}", "modified": False}, "results": {"sweep": {
        "cases": 300, "wall_seconds": wall,
        "calibration": calibration[0], "calibration_cases": calibration[1],
        "per_form": {
            "catalog": form("detection_rate", "detection_cases", catalog),
            "independent": form("detection_rate", "detection_cases", independent),
            "outside": form("unexplained_flag_rate", "outside_cases", outside),
            "null": form("false_positive_rate", "null_cases", null_fp)}}}}


def test_pooled_goals_add_the_seeds_counts():
    docs = {10: _document(10, (76 / 80, 80), (80 / 100, 100), (60 / 64, 64), (0.0, 60),
                          (150 / 160, 160), 700.0),
            11: _document(11, (79 / 80, 80), (90 / 100, 100), (55 / 60, 60), (3 / 60, 60),
                          (140 / 160, 160), 800.0)}
    out = pool(docs)
    goals = {g["goal_name"]: g for g in out["goals"]}
    catalog = goals["catalog forms detected"]
    assert (catalog["successes"], catalog["cases"]) == (155, 160)
    assert catalog["rate"] == pytest.approx(155 / 160)
    assert catalog["met"] and not catalog["met_with_95_confidence"]  # 96.9 %, low end < 95 %
    assert catalog["per_seed"]["10"] == {"rate": 0.95, "successes": 76, "cases": 80}
    independent = goals["independent truths detected"]
    assert independent["rate"] == pytest.approx(0.85) and independent["met"]
    fp = goals["null runs with a cause named (false positives)"]
    assert (fp["successes"], fp["cases"]) == (3, 120) and fp["sense"] == "at most"
    assert fp["met"] and not fp["met_with_95_confidence"]  # 2.5 %, high end above 5 %
    assert goals["magnitudes within 2σ (calibration)"]["successes"] == 290
    low, high = catalog["interval_95"]
    assert low < catalog["rate"] < high
    assert out["wall_seconds"] == {"10": 700.0, "11": 800.0}
    assert out["commits"] == {"10": "c10", "11": "c11"}


def test_the_truths_counts_pool_seed_by_seed():
    docs = {10: _document(10, (1.0, 1), (1.0, 1), (1.0, 1), (0.0, 1), (1.0, 1), 1.0),
            11: _document(11, (1.0, 1), (1.0, 1), (1.0, 1), (0.0, 1), (1.0, 1), 1.0)}
    docs[10]["results"]["sweep"]["per_effect"] = {
        "lugre_friction": {"detection_rate": 0.75, "detection_cases": 8, "calibration": 0.5,
                           "calibration_cases": 6},
        "ripple_torque": {"unexplained_flag_rate": 0.9, "outside_cases": 10}}
    docs[11]["results"]["sweep"]["per_effect"] = {
        "lugre_friction": {"detection_rate": 1.0, "detection_cases": 4, "calibration": None,
                           "calibration_cases": 0}}
    effects = pool(docs)["per_effect"]
    assert effects["lugre_friction"] == {"form": "independent", "detected": [10, 12],
                                         "flagged": [0, 0], "within_2_sigma": [3, 6]}
    assert effects["ripple_torque"]["form"] == "outside"
    assert effects["ripple_torque"]["flagged"] == [9, 10]
