"""The main study's parts as cases of the Dask engine (studies.run_main_study), on toy
parts with the real part names: each part after its dependencies, a failed part recorded
and the others kept, a sweeping part's cases on the study's own cluster (no nested
cluster)."""

import json
import operator
import sys

import cloudpickle

from cornerlab.studies import DEPENDS, PARTS, SOFT_DEPENDS, _submission_order, run_main_study

# The toy parts below are shipped to the workers by value (this module is not
# importable there).
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def _ok(out, progress, engine):
    out.mkdir(parents=True, exist_ok=True)
    return {"value": 1}


def _broken(out, progress, engine):
    raise RuntimeError("identification blew up")


def _sweeping(out, progress, engine):
    """Like the multi-start: its cases through the engine it is handed."""
    from cornerlab.sweeps.engine import run_cases

    out.mkdir(parents=True, exist_ok=True)
    outcomes, info = run_cases(operator.mul, [(k, k) for k in range(6)], progress=False,
                               **engine)
    (out / "generator.txt").write_text(str(sum(o.value for o in outcomes)))
    return {"engine": info.engine, "engine_workers": info.workers, "sum": sum(
        o.value for o in outcomes)}


def _reads_generator(out, progress, engine):
    """Like compare: reads what its dependency wrote (fails if it ran first)."""
    return {"generator": int((out.parent / "optimize" / "generator.txt").read_text())}


TABLE = [("square_abb", _ok), ("friction_identification", _broken),
         ("friction_validation", _ok), ("optimize", _sweeping), ("compare", _reads_generator)]


def test_every_part_is_submitted_after_what_it_reads_longest_first():
    names = [name for name, _ in PARTS]
    order = _submission_order(names)
    assert sorted(order) == sorted(names)
    for name in names:
        for dep in DEPENDS.get(name, ()) + SOFT_DEPENDS.get(name, ()):
            assert order.index(dep) < order.index(name), (dep, name)
    # the longest independent part first (Dask starts what was submitted first)
    assert order[0] == "kuka_kr300"
    # a dependency left out of the selection is read from its folder: no constraint
    assert _submission_order(["compare", "square_abb"]) == ["compare", "square_abb"]


def _check(summary, out):
    assert summary["failed"]["friction_identification"] == "RuntimeError: identification blew up"
    assert "needs friction_identification" in summary["failed"]["friction_validation"]
    assert summary["parts"]["square_abb"] == {"value": 1}
    assert summary["parts"]["compare"] == {"generator": sum(k * k for k in range(6))}
    assert json.loads((out / "summary.json").read_text())["failed"] == summary["failed"]
    # every part's cost, a skipped one's nothing (test_sweep_engine checks the counting)
    assert set(summary["cpu_seconds"]) == set(summary["parts"])
    assert summary["cpu_seconds"]["friction_validation"] == 0.0


def test_study_inline_records_failures_and_respects_dependencies(tmp_path):
    summary = run_main_study(tmp_path, progress=False, workers=1, table=TABLE)
    _check(summary, tmp_path)
    assert summary["engine"]["engine"] == "inline"
    # workers=1 reaches the sweeping part: no second worker for its cases
    assert summary["parts"]["optimize"]["engine_workers"] == 1


def test_study_inline_without_workers_lets_a_sweeping_part_use_its_cluster(tmp_path):
    summary = run_main_study(tmp_path, progress=False, parts=["optimize"],
                             table=[("optimize", _sweeping)])
    assert summary["engine"]["engine"] == "inline"
    assert summary["parts"]["optimize"]["engine"] == "dask-local"  # on its own: its cluster


def test_study_on_dask_sweeping_part_uses_the_study_cluster(tmp_path):
    summary = run_main_study(tmp_path, progress=False, workers=2, table=TABLE)
    _check(summary, tmp_path)
    assert summary["engine"] == {"engine": "dask-local", "workers": 2}
    # the multi-start's cases went to the running cluster, not a nested one, and to its
    # 2 compute workers (the sweeping parts wait on workers of their own)
    assert summary["parts"]["optimize"]["engine"] == "dask-scheduler"
    assert summary["parts"]["optimize"]["engine_workers"] == 2


def test_study_on_a_cluster_started_elsewhere_runs_its_sweeping_parts_one_at_a_time(tmp_path):
    """A cluster without the study's worker resources: a sweeping part holds one of its
    workers while it waits, so the sweeping parts are chained (two waiting at once on a
    two-worker cluster would leave no worker for their cases)."""
    from distributed import LocalCluster

    table = TABLE + [("kuka_kr300", _sweeping)]  # a second sweeping part beside optimize
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=40) as cluster:
        summary = run_main_study(tmp_path, progress=False, table=table,
                                 scheduler=cluster.scheduler_address)
    _check(summary, tmp_path)
    assert summary["engine"] == {"engine": "dask-scheduler", "workers": 2}
    assert summary["parts"]["kuka_kr300"]["sum"] == sum(k * k for k in range(6))
