r"""The detection sweep: how often the diagnosis names what a realistic lab twin hid.

`cornerlab sweep detection --cases N --seed S --out DIR [--workers W | --scheduler ADDR]
[--resume]`. Case i is drawn from the seed pair (S, i) alone, so a sweep of N cases is
the first N cases of any longer one and a resumed sweep draws the same cases:

  * every fifth case (i % 5 == 0) is a null run (nothing hidden): >= 20 % null;
  * the others hide one truth (truths/library.py): a catalog form, an independent truth
    or one outside every catalog, with its joint and a magnitude log-uniform over its
    range, on one experiment (square, circle, sine, constant-velocity; a truth that acts
    only in some, e.g. a hidden integrator only under Ki = 0, is hidden in one of those);
  * the lab twin (truths/twin.py: encoders in counts, the drive's delays and hidden
    gains drawn per seed, a noisy quantized torque log, the camera's noise) makes the run
    and `cornerlab.diagnosis.diagnose.diagnose` diagnoses it.

The cases run on the one sweep engine (sweeps/engine.py, Dask distributed). Each finished
case is appended to DIR/cases.csv at once (one whole line per write, flushed), so a
killed sweep keeps what it finished and `--resume` runs only the cases not in the file.
A case that raises or times out is a row with status `failed` and its error. At the end
DIR/summary.json holds the rates (definitions in `summarize`) and DIR holds the plots:
detection rate against magnitude per effect, and the calibration histogram.
"""

import csv
import dataclasses as dc
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

EXPERIMENTS = ("square", "circle", "sine", "constant-velocity")
GROUP_SHARES = {"catalog": 0.35, "independent": 0.4, "outside": 0.25}  # of non-null cases
NULL_EVERY = 5  # case i is a null run when i % NULL_EVERY == 0
COLUMNS = ["key", "index", "status", "error", "truth", "form", "joint", "magnitude",
           "experiment", "seed", "causes", "aliases", "rejected", "unexplained", "detected",
           "aliased", "wrong_name", "false_positive", "unexplained_flag", "null_unexplained",
           "calibration_z",
           "within_2sigma", "gain_camera", "gain_encoder", "gain_torque", "gain_kind",
           "twin_seconds", "diagnosis_seconds", "wall_seconds"]


@dc.dataclass
class DetectionSweepConfig:
    """What a sweep draws and how long each case runs."""

    cases: int = 300
    seed: int = 0
    experiments: list[str] = dc.field(default_factory=lambda: list(EXPERIMENTS))
    duration: float = 3.0  # s of motion for sine and constant-velocity (short: a case is seconds)
    circle_travel_time: float = 4.0  # s
    timeout: float = 300.0  # s per case on a worker


# Mean wall time of a case by experiment, on 2 workers (seed 9's 300 cases, 2026-12-22):
# a square's run is its whole 9.8 s motion, the others' 3-4 s.
EXPECTED_CASE_SECONDS = {"square": 7.5, "sine": 4.7, "circle": 4.3, "constant-velocity": 3.1}


def longest_first(cases: list[dict]) -> list[dict]:
    """The cases in the order they are submitted: longest expected first (the longest-
    processing-time rule), so a sweep does not end on a long case running alone while the
    other workers idle. Stable: cases of one experiment keep their order. The order
    changes no result: each case draws from its own seed."""
    return sorted(cases, key=lambda c: -EXPECTED_CASE_SECONDS.get(c["experiment"], 0.0))


def draw_case(config: DetectionSweepConfig, index: int) -> dict:
    """Case `index` of the sweep (a plain dict: it travels to a Dask worker)."""
    from cornerlab.truths.library import FORMS, NULL, draw_truth

    rng = np.random.default_rng([int(config.seed), int(index)])
    experiment = str(config.experiments[int(rng.integers(len(config.experiments)))])
    if index % NULL_EVERY == 0:
        name = NULL
    else:
        groups = list(GROUP_SHARES)
        group = groups[int(rng.choice(len(groups), p=list(GROUP_SHARES.values())))]
        names = [f.name for f in FORMS.values() if f.form == group]
        name = names[int(rng.integers(len(names)))]
    truth = draw_truth(name, rng)
    allowed = truth.spec.experiments if truth.spec is not None else ()
    if allowed and experiment not in allowed:
        # A truth that cannot act in the drawn experiment (a hidden integrator under
        # Ki above it) is hidden in one where it can.
        experiment = str(allowed[int(rng.integers(len(allowed)))])
    return {"key": f"case{index:04d}", "index": int(index), "experiment": experiment,
            "truth": truth.to_json(), "seed": int(1_000_000 * config.seed + index),
            "duration": float(config.duration),
            "circle_travel_time": float(config.circle_travel_time)}


def run_case(case: dict, out_dir: str) -> dict:
    """Worker side: make the run, diagnose it, score it. Returns the cases.csv row."""
    from cornerlab.diagnosis.diagnose import diagnose
    from cornerlab.diagnosis.experiments import ExperimentConfig
    from cornerlab.truths.library import Truth
    from cornerlab.truths.twin import make_truth_run

    t0 = time.perf_counter()
    truth = Truth.from_json(case["truth"])
    folder = Path(out_dir) / "cases" / case["key"]
    experiment_config = ExperimentConfig(duration=case["duration"],
                                         circle_travel_time=case["circle_travel_time"])
    run_dir = make_truth_run(case["experiment"], truth, folder, seed=case["seed"],
                             experiment_config=experiment_config, overwrite=True)
    sealed = json.loads((folder / "truth.sealed.json").read_text(encoding="utf-8"))
    if not sealed.get("complete", True):
        raise RuntimeError(f"lab twin run stopped: {sealed.get('stop_reason')}")
    t1 = time.perf_counter()
    report = diagnose([run_dir], folder / "diagnosis", progress=False, plots=False)
    t2 = time.perf_counter()
    row = score_case(case, truth, report, expected_values(truth, sealed))
    row.update(twin_seconds=t1 - t0, diagnosis_seconds=t2 - t1)
    return row


def expected_values(truth, sealed) -> dict:
    """The values a right diagnosis reports for the hidden truth (calibration).

    An extra reference dead time adds to the drive's own, drawn within its tolerance:
    the run shows their sum, so the diagnosis is scored on the total dead time
    (reference_delay_samples), which it can know, not on how the sum splits."""
    expected = dict(sealed["truth"].get("expected", {}))
    if truth.name == "delay" and "extra_delay_samples" in expected:
        drive = sealed.get("drive") or {}
        expected = {"reference_delay_samples": float(drive["reference_delay_samples"])
                    + float(expected["extra_delay_samples"])}
    return expected


def identifiable(truth, expected) -> bool:
    """Whether a run can show the truth at all. An extra reference dead time whose total
    with the drive's own (drawn within the drive's spread around the default, LabDrive)
    stays within that spread of the default is a drive setting the lab might have had:
    the run equals a null run on another drive, and no diagnosis can name it (seed 0's
    case 183: 2 extra samples on a drive drawn one sample fast)."""
    if truth.name != "delay" or "reference_delay_samples" not in expected:
        return True
    from cornerlab.diagnosis.lab_drive import LabDrive
    from cornerlab.systems.axis_computer import AxisComputerConfig

    default = AxisComputerConfig().reference_delay_samples
    return abs(float(expected["reference_delay_samples"]) - default) > LabDrive().delay_spread


def _label(effect, joint):
    return f"{effect}[{joint}]" if joint not in (None, "") else str(effect)


def score_case(case, truth, report, expected) -> dict:
    """One row: what the diagnosis said, and whether it was right.

    detected: a named cause has an accepted name on an accepted joint; aliased: not
    detected, but an alias group has such a member; wrong_name: a named cause that is not
    the truth (on a null run or an out-of-catalog truth, any cause); unexplained_flag: an
    out-of-catalog truth left in `unexplained` on its own joint with no cause named;
    null_unexplained: a null run with anything in `unexplained`; a truth no run can show
    (`identifiable`) is not scored for detection; calibration_z:
    (fitted - true) / sigma of the matched cause's parameter(s) whose true value is known
    (the largest |z|), within_2sigma: |z| <= 2.
    """
    causes = list(report.get("causes", []))
    spec = truth.spec
    matched, wrong = [], []
    for c in causes:
        ok = spec is not None and spec.names_it(c.get("effect", ""), c.get("joint"), truth.joint)
        (matched if ok else wrong).append(c)
    z = math.nan
    for c in matched:
        zs = []
        for key, true in expected.items():
            value, sigma = c.get("parameters", {}).get(key), c.get("uncertainty", {}).get(key)
            if value is not None and sigma is not None and np.isfinite(sigma) and sigma > 0:
                zs.append((float(value) - float(true)) / float(sigma))
        if zs:
            z = max(zs, key=abs)
            break
    members = [m for a in report.get("aliases", []) for m in a.get("members", [])]
    aliased = not matched and spec is not None and any(
        spec.names_it(m.get("effect", ""), m.get("joint"), truth.joint) for m in members)
    aliases = [" | ".join(_label(m.get("effect"), m.get("joint")) for m in a.get("members", []))
               for a in report.get("aliases", [])]
    on_joint = any(u.get("joint") is not None and truth.joint is not None
                   and int(u["joint"]) == int(truth.joint) for u in report.get("unexplained", []))
    unexplained = [_label(u.get("channel"), u.get("joint")) for u in report.get("unexplained", [])]
    gain = report.get("gain", {}) or {}
    is_null = truth.form == "null"
    nameable = truth.form in ("catalog", "independent") and identifiable(truth, expected)
    return {
        "key": case["key"], "index": case["index"], "status": "ok", "error": "",
        "truth": truth.name, "form": truth.form, "joint": truth.joint if truth.joint else "",
        "magnitude": truth.magnitude, "experiment": case["experiment"], "seed": case["seed"],
        "causes": ";".join(_label(c.get("effect"), c.get("joint")) for c in causes),
        "aliases": ";".join(aliases), "rejected": len(report.get("rejected", [])),
        "unexplained": ";".join(unexplained),
        # Out-of-catalog truths have no name to find: they are scored by unexplained_flag.
        "detected": bool(matched) if nameable else "",
        "aliased": aliased if nameable else "",
        "wrong_name": bool(wrong),
        "false_positive": bool(causes) if is_null else "",
        "unexplained_flag": (on_joint and not causes) if truth.form == "outside" else "",
        "null_unexplained": bool(unexplained) if is_null else "",
        "calibration_z": z, "within_2sigma": (abs(z) <= 2.0) if np.isfinite(z) else "",
        "gain_camera": gain.get("camera", math.nan), "gain_encoder": gain.get("encoder", math.nan),
        "gain_torque": gain.get("torque", math.nan), "gain_kind": report.get("gain_kind", ""),
    }


def failed_row(case, error, wall) -> dict:
    row = {k: "" for k in COLUMNS}
    t = case["truth"]
    row.update(key=case["key"], index=case["index"], status="failed", error=error,
               truth=t["name"], form=t["form"], joint=t["joint"] or "", magnitude=t["magnitude"],
               experiment=case["experiment"], seed=case["seed"], wall_seconds=wall)
    return row


class CasesFile:
    """DIR/cases.csv, appended one whole line per finished case (flushed and synced), so
    a killed sweep leaves complete rows only (a torn last line is dropped on reading)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        if not self.path.exists():
            self._write(",".join(COLUMNS) + "\n")

    def _write(self, text):
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, text.encode("utf-8"))
            os.fsync(fd)
        finally:
            os.close(fd)

    def append(self, row: dict) -> None:
        buffer = io.StringIO()
        csv.DictWriter(buffer, COLUMNS, lineterminator="\n").writerow(
            {k: _cell(row.get(k, "")) for k in COLUMNS})
        self._write(buffer.getvalue())

    def rows(self) -> list[dict]:
        text = self.path.read_text(encoding="utf-8")
        if not text.endswith("\n"):  # a line torn by a kill
            text = text[:text.rfind("\n") + 1]
        header = text.split("\n", 1)[0]
        if header != ",".join(COLUMNS):
            raise ValueError(f"{self.path}: header is not the detection sweep's columns")
        return list(csv.DictReader(io.StringIO(text)))


def _cell(value):
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return value


def run_detection_sweep(config: DetectionSweepConfig, out_dir, *, workers=None, scheduler=None,
                        resume=False, progress=True, cases=None) -> dict:
    """Run (or resume) a sweep into out_dir; returns the summary (also DIR/summary.json).

    cases: a list of case dicts to run instead of the drawn ones (tests)."""
    from cornerlab.runs.atomic import write_text_atomic
    from cornerlab.sweeps.engine import run_cases

    out = Path(out_dir)
    if config.cases < 1:
        raise ValueError(f"--cases must be >= 1, got {config.cases}")
    unknown = [e for e in config.experiments if e not in EXPERIMENTS]
    if unknown:
        raise ValueError(f"sweep experiments: unknown {unknown}; known: {', '.join(EXPERIMENTS)}")
    settings = out / "sweep.json"
    drawn = cases if cases is not None else [draw_case(config, i) for i in range(config.cases)]
    described = {**dc.asdict(config), "cases": len(drawn)}
    if (out / "cases.csv").exists() and not resume:
        raise FileExistsError(f"{out / 'cases.csv'} exists: pass --resume to continue that "
                              "sweep, or choose another --out")
    if resume and settings.exists():
        before = json.loads(settings.read_text(encoding="utf-8"))
        changed = [k for k in described if k != "cases" and before.get(k) != described[k]]
        if changed:
            raise ValueError(f"--resume: {settings} was written with other settings "
                             f"({', '.join(changed)}); the cases would differ")
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(settings, json.dumps(described, indent=2) + "\n")
    table = CasesFile(out / "cases.csv")
    done = {r["key"] for r in table.rows()}
    todo = longest_first([c for c in drawn if c["key"] not in done])
    wall0 = time.perf_counter()

    def on_result(outcome):
        case = todo[outcome.index]
        if outcome.ok:
            row = dict(outcome.value)
            row["wall_seconds"] = outcome.wall_seconds
        else:
            row = failed_row(case, outcome.error, outcome.wall_seconds)
        table.append(row)

    info = None
    if todo:
        _, info = run_cases(run_case, [(c, str(out)) for c in todo],
                            keys=[c["key"] for c in todo], workers=workers,
                            scheduler=scheduler, timeout=config.timeout, on_result=on_result,
                            progress=progress, description="detection sweep")
    wall = time.perf_counter() - wall0
    rows = [r for r in table.rows() if r["key"] in {c["key"] for c in drawn}]
    summary = summarize(rows)
    summary.update(
        cases=len(drawn), cases_run_now=len(todo), resumed=bool(resume and done),
        engine=info.engine if info else "none (all cases were finished)",
        workers=info.workers if info else 0, scheduler=info.scheduler if info else "",
        wall_seconds=wall, settings=described)
    missing = sorted({c["key"] for c in drawn} - {r["key"] for r in rows})
    summary["missing"] = missing
    write_text_atomic(out / "summary.json", json.dumps(_finite(summary), indent=2) + "\n")
    plot_detection(rows, out)
    return summary


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def _true(cell) -> bool:
    return str(cell) == "True"


def _rate(rows, column):
    """(share of rows whose column is True, number of rows where it applies)."""
    applicable = [r for r in rows if r.get(column, "") != ""]
    if not applicable:
        return math.nan, 0
    return sum(_true(r[column]) for r in applicable) / len(applicable), len(applicable)


def _rates(rows) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    detection, n_det = _rate(ok, "detected")
    out = {"cases": len(rows), "failed": len(rows) - len(ok), "detection_rate": detection,
           "detection_cases": n_det}
    out["wrong_name_rate"], _ = _rate([r for r in ok if r["form"] != "null"], "wrong_name")
    out["false_positive_rate"], out["null_cases"] = _rate(ok, "false_positive")
    out["aliased_rate"], _ = _rate(ok, "aliased")
    out["unexplained_flag_rate"], out["outside_cases"] = _rate(ok, "unexplained_flag")
    out["null_unexplained_rate"], _ = _rate(ok, "null_unexplained")
    out["calibration"], out["calibration_cases"] = _rate(ok, "within_2sigma")
    return out


def summarize(rows) -> dict:
    """The sweep's rates, over the cases that finished (failed ones are counted apart):

    detection_rate        truth named on the right joint (catalog and independent truths)
    aliased_rate          not named, but in an alias group (the report says which experiment
                          would separate it)
    wrong_name_rate       a cause named that is not the truth (every non-null case)
    false_positive_rate   any cause on a null run
    unexplained_flag_rate out-of-catalog truths left unexplained on their joint, no cause
    null_unexplained_rate null runs with anything unexplained (what the flag is worth)
    calibration           matched causes whose magnitude is within 2 sigma of the truth
    and the same per truth form (catalog / independent / outside / null) and per effect.
    """
    summary = _rates(rows)
    summary["per_form"] = {form: _rates([r for r in rows if r["form"] == form])
                           for form in ("catalog", "independent", "outside", "null")}
    summary["per_effect"] = {name: _rates([r for r in rows if r["truth"] == name])
                             for name in sorted({r["truth"] for r in rows})}
    summary["failures"] = [{"key": r["key"], "truth": r["truth"], "error": r["error"]}
                           for r in rows if r["status"] != "ok"]
    ok = [r for r in rows if r["status"] == "ok"]
    summary["median_case_seconds"] = float(np.median([float(r["wall_seconds"]) for r in ok])) \
        if ok else math.nan
    return summary


def plot_detection(rows, out: Path) -> list[Path]:
    """detection_vs_magnitude.png (per effect) and calibration_histogram.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cornerlab.runs.atomic import write_bytes_atomic

    ok = [r for r in rows if r["status"] == "ok" and r["detected"] != ""]
    names = sorted({r["truth"] for r in ok})
    paths = []
    cols = 4
    nrows = max(1, math.ceil(len(names) / cols))
    fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 2.4 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        sel = [r for r in ok if r["truth"] == name]
        m = np.abs([float(r["magnitude"]) for r in sel])
        d = np.array([_true(r["detected"]) for r in sel], float)
        ax.scatter(m, d + np.linspace(-0.04, 0.04, len(d)), s=12, alpha=0.6)
        if len(m) >= 4:  # the rate in magnitude thirds
            edges = np.quantile(m, [0, 1 / 3, 2 / 3, 1])
            centres, rates = [], []
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                inside = (m >= lo) & (m <= hi)
                centres.append(np.sqrt(lo * hi) if lo > 0 else hi)
                rates.append(d[inside].mean())
            ax.plot(centres, rates, "o-", color="C3")
        ax.set_xscale("log")
        ax.set_ylim(-0.1, 1.1)
        ax.set_title(name, fontsize=9)
    for ax in list(axes.flat)[len(names):]:
        ax.axis("off")
    fig.supxlabel("magnitude (|drawn value|, the truth's unit)")
    fig.supylabel("detected (1) / not (0); line: rate")
    fig.tight_layout()
    paths.append(_save(fig, out / "detection_vs_magnitude.png", write_bytes_atomic))
    z = np.array([float(r["calibration_z"]) for r in rows
                  if r["status"] == "ok" and r["calibration_z"] not in ("", None)])
    fig, ax = plt.subplots(figsize=(5, 3.2))
    if len(z):
        ax.hist(np.clip(z, -8, 8), bins=np.linspace(-8, 8, 33))
    ax.axvline(-2, color="k", ls="--")
    ax.axvline(2, color="k", ls="--")
    ax.set_xlabel("(fitted - true) / reported sigma (clipped at +-8)")
    ax.set_ylabel("causes")
    ax.set_title(f"calibration: {np.mean(np.abs(z) <= 2):.0%} within 2 sigma" if len(z)
                 else "calibration: no matched cause with a known true value")
    fig.tight_layout()
    paths.append(_save(fig, out / "calibration_histogram.png", write_bytes_atomic))
    plt.close("all")
    return paths


def _save(fig, path, write_bytes_atomic):
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    write_bytes_atomic(path, buffer.getvalue())
    return path
