"""The main study: every experiment cornerlab has, on the shipped defaults, one report.

`cornerlab study --out DIR` (and `make study`) runs each part into DIR/<part>/ and
writes DIR/summary.json with the headline figures of every part.
"""

import json
import time
from pathlib import Path

from cornerlab.runs.atomic import write_text_atomic


def _square_abb(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.diagrams.square import SquareStudyConfig, run_square

    report = run_square(SquareStudyConfig(), out, progress=progress, overwrite=True).report
    return {k: report[k] for k in ("encoder_max_path_error_m", "encoder_rms_path_error_m",
                                   "camera_max_path_error_m", "camera_rms_path_error_m")}


def _friction_identification(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.identification.friction_identification import run_friction_identification

    report = run_friction_identification(out, progress=progress, overwrite=True)
    return {"fit_error": report["fit_error"]}


def _friction_validation(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.diagrams.friction_experiments import run_friction_validation

    # With the maps this study just identified (a sibling part's folder).
    report = run_friction_validation(out, map_dir=out.parent / "friction_identification",
                                     progress=progress, overwrite=True, **engine)
    return {k: report[k] for k in ("sine", "circle", "improvement_pct", "thesis")}


def _optimize(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.optimization.motion_generator import run_optimize

    report = run_optimize(out, progress=progress, **engine)
    sides = [{**{k: side[k] for k in ("cost", "peak_speed_m_s", "duration_s", "converged",
                                      "initial_cost")},
              "distinct_minima": len(side["local_minima"]),
              "best_starts": len(side["local_minima"][0]["starts"])}
             for side in report["sides"]]
    single = [{k: s[k] for k in ("cost", "duration_s", "ipopt_status", "wall_seconds")}
              for s in report["single_start"]]
    return {"sides": sides, "single_start": single, "wall_seconds": report["wall_seconds"],
            **{k: report[k] for k in ("one_side_single_start_seconds", "starts", "workers")}}


def _compare(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.diagrams.compare import run_compare

    # With the generators this study just optimized (a sibling part's folder).
    opt = out.parent / "optimize"
    return run_compare(out, progress=progress, generator_file=opt / "generator.yaml",
                       single_start_file=opt / "generator_single_start.yaml")


def _kuka(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.diagnosis.kuka_study import default_data_dir, run_kuka_study

    data = default_data_dir()
    if not (Path(data) / "A").exists():
        print(f"KUKA KR300 data not found in {data}: set CORNERLAB_KUKA_DATA (skipped)")
        return {"skipped": f"no data in {data}"}
    return run_kuka_study(out, progress=progress, **engine)


def _diagnose_lab_twin(out: Path, progress: bool, engine: dict) -> dict:
    """The diagnosis on the shipped lab-twin run; the sealed truth is read only here,
    after the diagnosis, to say whether it was right."""
    from cornerlab.data import LAB_TWIN_RUN, shipped_path
    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.lab_twin import SEALED_NAME

    report = diagnose([shipped_path(LAB_TWIN_RUN, "run")], out, progress=progress)
    truth = json.loads(shipped_path(LAB_TWIN_RUN, SEALED_NAME).read_text())["effects"]
    named = [{"effect": c["effect"], "joint": c["joint"], "parameters": c["parameters"]}
             for c in report["causes"]]
    return {"named": named, "hidden": truth, "gain": report["gain"],
            "right": sorted((c["effect"], c["joint"] or 0) for c in named)
            == sorted((h["effect"], h["joint"] or 0) for h in truth)}


def _thesis_puzzle(out: Path, progress: bool, engine: dict) -> dict:
    from cornerlab.diagnosis.thesis_puzzle import run_thesis_puzzle

    result = run_thesis_puzzle(out, progress=progress)
    return {k: result[k] for k in ("twin_measured_like_the_thesis", "thesis", "named_causes",
                                   "hidden", "replay_rms_on_unseen_circle",
                                   "gain_on_unseen_circle")}


def _fidelity(out: Path, progress: bool, engine: dict) -> dict:
    """The thesis' measured figures beside the lab model's (issue 16, fidelity/): with the
    maps and generators this study identified and optimized when those parts ran."""
    from cornerlab.fidelity.lab_study import run_lab_fidelity
    from cornerlab.identification.friction_map import MAP_FILE_NAMES

    maps = out.parent / "friction_identification"
    generator = out.parent / "optimize" / "generator.yaml"
    report = run_lab_fidelity(
        out, progress=progress,
        map_dir=maps if (maps / MAP_FILE_NAMES["encoder"]).is_file() else None,
        generator_file=generator if generator.is_file() else None,
        workers=engine.get("workers", 1 if engine else None))
    return {k: report[k] for k in ("robot_model", "belief_model", "map_dir", "generator_file",
                                   "orbital_gains", "optimization_as_posed",
                                   "generator_file_peak_speeds_m_s", "within", "count",
                                   "rows")}


# (part name, function(out_dir, progress, engine) -> headline dict), in README's order.
# `engine` is how a part that sweeps on Dask runs its own cases: {} on its own (its
# default LocalCluster), {"workers": 1} (in this process) or {"scheduler": ADDRESS}.
PARTS = [
    ("square_abb", _square_abb),
    ("friction_identification", _friction_identification),
    ("friction_validation", _friction_validation),
    ("optimize", _optimize),
    ("compare", _compare),
    ("diagnosis_lab_twin", _diagnose_lab_twin),
    ("thesis_puzzle", _thesis_puzzle),
    ("kuka_kr300", _kuka),
    ("fidelity", _fidelity),
]

# What a part reads from a sibling part's folder. A hard dependency that failed skips
# the part (with that reason); fidelity's are soft (it falls back to models/ when the
# maps or generators are missing) but it waits for them, so it reads this study's.
DEPENDS = {"friction_validation": ("friction_identification",), "compare": ("optimize",)}
SOFT_DEPENDS = {"fidelity": ("friction_identification", "optimize")}

# Parts whose own cases go to the study's cluster (below, `_run_part`).
FANS_OUT = {"optimize", "friction_validation", "kuka_kr300"}

# Longest first among the parts ready together (measured wall_seconds, idle machine
# order): Dask starts what was submitted first, so a long part does not start last.
_LONGEST_FIRST = ["kuka_kr300", "optimize", "friction_validation", "fidelity",
                  "friction_identification", "thesis_puzzle", "compare",
                  "diagnosis_lab_twin", "square_abb"]


def _submission_order(names: list[str]) -> list[str]:
    """The selected parts, each after its (selected) dependencies, longest first among
    those at the same depth; a dependency not selected is read from its kept folder."""
    depth: dict[str, int] = {}
    for name in names:  # PARTS order lists every dependency before its dependents
        deps = [d for d in DEPENDS.get(name, ()) + SOFT_DEPENDS.get(name, ()) if d in depth]
        depth[name] = 1 + max((depth[d] for d in deps), default=-1)
    return sorted(names, key=lambda n: (depth[n], (_LONGEST_FIRST + [n]).index(n)))


def _run_part(name: str, part, out: Path, progress: bool, inline_workers=None) -> dict:
    """One study part as a case of the Dask engine (module level: it is pickled).

    Nested sweeps: a part that sweeps (the multi-start's 32 solves, the friction
    validation's runs, the two KR300 diagnoses) must not start a LocalCluster inside a
    worker: a worker's process is a daemon that cannot start worker processes, and two
    clusters on two cores would run four processes at once. Its cases go to the study's
    own cluster instead, and its worker waits for them: a WAITING worker of the study's
    local cluster, beside one compute worker per core (sweeps/engine.py). Not
    `secede`/`worker_client`:
    that runs a second task in the waiting part's process, in another thread, and
    concurrent imports there failed (`KeyError: 'scipy'` in a measured `make study`);
    one task per process keeps pydrake and scipy single-threaded. Every other part runs
    what it sweeps in its own process (`workers=1`)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not on a Dask worker: the inline engine
        # `--workers N` reaches a sweeping part run inline (N = 1: its cases in this
        # process too); without it the part's own default cluster.
        return part(out, progress, {"workers": inline_workers} if inline_workers else {})
    if name not in FANS_OUT:
        return part(out, progress, {"workers": 1})
    return part(out, progress, {"scheduler": worker.scheduler.address})


def run_main_study(out: Path, progress: bool = True, parts=None, results: bool = False,
                   *, workers: int | None = None, scheduler: str | None = None,
                   table=None) -> dict:
    """Every part (or those named in ``parts``) into OUT/<part>/, OUT/summary.json; with
    ``results``, each part's summary also becomes docs/results/study_<part>.json.

    The parts are cases of the Dask engine (`sweeps.engine.run_cases`: `workers` local
    processes or the cluster at `scheduler`), each started when the parts it reads
    (DEPENDS, SOFT_DEPENDS) have finished; one part alone, or workers=1, runs in this
    process. A part that fails is recorded in summary.json (``failed``: its error), the
    parts that need it are skipped and the others go on. ``table`` replaces PARTS
    (tests)."""
    from cornerlab.figures.study_results import publish_study_part
    from cornerlab.sweeps.engine import run_cases

    table = dict(table or PARTS)
    out = Path(out)
    unknown = sorted(set(parts or ()) - set(table))
    if unknown:
        raise ValueError(f"study: unknown part(s) {', '.join(unknown)}; "
                         f"known: {', '.join(table)}")
    names = _submission_order([name for name in table if not parts or name in parts])
    summary = {"parts": {}, "wall_seconds": {}, "cpu_seconds": {}, "failed": {}}
    inline = (workers == 1 or len(names) == 1) and not scheduler
    t0 = time.perf_counter()

    def finished(outcome) -> None:
        name = outcome.key
        if outcome.ok:
            summary["parts"][name] = outcome.value
        else:
            summary["parts"][name] = {"error": outcome.error}
            summary["failed"][name] = outcome.error
        summary["wall_seconds"][name] = round(outcome.wall_seconds, 2)
        # Its process's and its own sweep's cases' (sweeps/engine.py): the parts share
        # the cores, so a part's wall time says little about what it cost.
        summary["cpu_seconds"][name] = round(outcome.cpu_seconds, 1)
        if name == "fidelity" and outcome.ok:  # the table of issue 16 at the top level
            summary["fidelity"] = outcome.value["rows"]
        summary["study_wall_seconds"] = round(time.perf_counter() - t0, 2)
        write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
        if progress:
            state = "done" if outcome.ok else f"FAILED ({outcome.error})"
            print(f"== {name}: {state} in {outcome.wall_seconds:.0f} s", flush=True)
            if not outcome.ok and outcome.traceback:
                print(outcome.traceback, flush=True)
        if results and outcome.ok:
            publish_study_part(name, outcome.value)

    index = {name: i for i, name in enumerate(names)}
    after = [[index[d] for d in DEPENDS.get(n, ()) + SOFT_DEPENDS.get(n, ()) if d in index]
             for n in names]
    needs = [[index[d] for d in DEPENDS.get(n, ()) if d in index] for n in names]
    sweeping = [i for i, n in enumerate(names) if n in FANS_OUT]
    if scheduler:
        # A cluster started elsewhere has no waiting workers: a sweeping part holds one
        # of its workers, so they run one after another.
        for earlier, later in zip(sweeping, sweeping[1:], strict=False):
            after[later].append(earlier)
    # Inline, a part shows its own progress bars; on workers the study's bar and the
    # lines above do (bars from two processes would interleave).
    cases = [(name, table[name], out / name, progress and inline,
              workers if inline else None) for name in names]
    _, engine = run_cases(_run_part, cases, keys=names, workers=None if inline else workers,
                          scheduler=scheduler, on_result=finished, progress=progress,
                          description="study parts", inline=inline, after=after,
                          needs=needs, waiting=None if inline else sweeping)
    summary["engine"] = {"engine": engine.engine, "workers": engine.workers}
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    if summary["failed"]:
        print(f"study: {len(summary['failed'])} part(s) failed: "
              + "; ".join(f"{k}: {v}" for k, v in summary["failed"].items()), flush=True)
    return summary
