"""README's tables, generated from the committed results files.

A table lives in README.md between `<!-- results:NAME -->` and `<!-- /results:NAME -->`
and is made from `docs/results/NAME.json` (written by the command that measured it, see
`figures/results_file.py`) by the renderer registered for NAME below; the block ends with
the file, the command and the date it came from. `NAME.PART` names a second table of the
same file (e.g. `study_kuka_kr300.causes`).

    python -m cornerlab.figures.readme_tables          # rewrite README's blocks in place
    python -m cornerlab.figures.readme_tables --check  # exit 1 if README differs from the files

`tests/test_readme_tables.py` runs the check, so a README number that no file gives fails.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

from cornerlab.figures.measurement_tables import RENDERERS as MEASUREMENT_RENDERERS
from cornerlab.figures.results_file import RESULTS_DIR, read_results

README = Path(__file__).resolve().parent.parent / "README.md"
OPEN = re.compile(r"<!-- results:([A-Za-z0-9_-]+(?:\.[A-Za-z0-9_-]+)?) -->")
CLOSE = "<!-- /results:{name} -->"


from cornerlab.figures.formats import _missing, _rms, _table, length, percent  # noqa: E402, F401

# -- one renderer per results file: its "results" -> markdown ----------------------------
# The thesis' measurement on the real robot beside which the square is shown (sec 7.2): a
# reference quoted from the thesis, not a cornerlab result.
THESIS_SQUARE = {"encoder_max_m": 56.4e-6, "camera_max_m": 2.2e-3}


def _square_abb(r: dict) -> str:
    return _table(["square, ABB-style controller", "encoder max", "encoder RMS", "camera max",
                   "camera RMS"],
                  [["thesis (real robot, sec 7.2)", length(THESIS_SQUARE["encoder_max_m"]), "–",
                    length(THESIS_SQUARE["camera_max_m"]), "–"],
                   ["cornerlab, with ABB's friction feedforward",
                    *(length(r.get(k)) for k in ("encoder_max_path_error_m",
                                                 "encoder_rms_path_error_m",
                                                 "camera_max_path_error_m",
                                                 "camera_rms_path_error_m"))]])


def _diagnosis_lab_twin(r: dict) -> str:
    def names(causes):
        return ", ".join(f"`{c['effect']}`" + (f" joint {c['joint']}" if c.get("joint") else "")
                         for c in causes) or "none"

    gains = r.get("gain") or {}
    return _table(["shipped lab-twin run (`data/lab_twin_sine`)", "hidden", "named", "right",
                   "held-out gain"],
                  [["diagnosis", names(r["hidden"]), names(r["named"]),
                    "yes" if r["right"] else "**no**",
                    ", ".join(f"{k} {percent(v)}" for k, v in sorted(gains.items())
                              if v is not None) or "–"]])


def _thesis_puzzle(r: dict) -> str:
    th, tw = r["thesis"], r["twin_measured_like_the_thesis"]
    out = _table(["circle R = 0.15 m, 10 s", "encoder max path error", "camera max path error",
                  "camera error at rest"],
                 [["thesis (real IRB 1600)", length(th["circle_encoder_max_m"]),
                   length(th["circle_camera_max_m"]),
                   "~" + length(th["camera_offset_at_rest_m"])],
                  ["lab twin, nominal belief", length(tw["encoder_max_m"]),
                   length(tw["camera_max_m"]), length(tw["camera_at_rest_m"])]])
    rms = r.get("replay_rms_on_unseen_circle")
    gain = r.get("gain_on_unseen_circle") or {}
    channels = [c for c in ("encoder", "torque", "camera") if c in gain]
    if channels:
        rows = []
        if rms:
            rows += [["nominal belief, RMS", *(_rms(c, rms["nominal"].get(c)) for c in channels)],
                     ["extended model, RMS",
                      *(_rms(c, rms["extended"].get(c)) for c in channels)]]
        rows.append(["gain", *(percent(gain[c]) for c in channels)])
        out += "\n\n" + _table(["scored on the circle the diagnosis never saw", *channels], rows)
    return out


def _power_of_ten(value: float, digits: int = 3) -> str:
    """2.18·10^5, as README writes stiffnesses."""
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}·10^{int(exponent)}"


def _triple(values, scale: float, digits: int) -> str:
    return "(" + ", ".join(f"{v * scale:.{digits}f}" for v in values) + ")"


def _puzzle_named(cause) -> str:
    p, u = cause["parameters"], cause.get("uncertainty") or {}
    if cause["effect"] == "camera_registration":
        t, r = ("tx", "ty", "tz"), ("roll", "pitch", "yaw")
        return (f"t = {_triple([p[k] for k in t], 1e3, 3)} ± "
                f"{_triple([u.get(k, 0) for k in t], 1e3, 3)} mm; "
                f"rpy = {_triple([p[k] for k in r], 1e3, 2)} ± "
                f"{_triple([u.get(k, 0) for k in r], 1e3, 2)} mrad")
    if cause["effect"] == "joint_elasticity":
        return (f"k = {_power_of_ten(p['stiffness'])} ± "
                f"{_power_of_ten(u.get('stiffness', 0), 2)} N m/rad")
    return _cause_cell(cause)


def _puzzle_hidden(effect) -> str:
    m = effect["magnitude"]
    if effect["effect"] == "camera_registration":  # [tx, ty, tz, roll, pitch, yaw]
        return f"t = {_triple(m[:3], 1e3, 2)} mm; rpy = {_triple(m[3:], 1e3, 2)} mrad"
    if effect["effect"] == "joint_elasticity":
        return f"k = {_power_of_ten(m, 2)} N m/rad"
    if effect["effect"] == "joint_offset":
        return f"{m * 1e3:+.3f} mrad"
    return f"{m}"


def _thesis_puzzle_causes(r: dict) -> str:
    """Named (± 1 sigma, diagnosed on the sine run) beside hidden, per effect and joint."""
    rows: dict = {}
    for c in r["named_causes"]:
        rows.setdefault((c["effect"], c.get("joint") or 0), {})["named"] = _puzzle_named(c)
    for h in r.get("hidden") or []:
        rows.setdefault((h["effect"], h.get("joint") or 0), {})["hidden"] = _puzzle_hidden(h)
    return _table(["effect", "named (± 1σ)", "hidden"],
                  [[f"`{e}`" + (f" joint {j}" if j else ""), cells.get("named", "not named"),
                    cells.get("hidden", "–")] for (e, j), cells in sorted(rows.items())])


def _kuka_kr300(r: dict) -> str:
    rows = []
    for key in sorted(r["scores"], reverse=True):  # "B->A", "A->B"
        fit, test = key.split("->")
        g = r["scores"][key]["gain"]
        rows.append([f"{fit} → {test}", f"**{percent(g.get('torque'))}**",
                     percent(g.get("link")), percent(g.get("encoder"))])
    return _table(["fitted → scored", "torque", "link encoders", "motor position"], rows)


def _cause_cell(cause) -> str:
    """A named cause's parameters with their 1-sigma, in the units README uses."""
    p, u = cause["parameters"], cause.get("uncertainty") or {}
    if cause["effect"] == "joint_offset":
        return f"{p['zero_offset'] * 1e3:+.3f} ± {u.get('zero_offset', 0) * 1e3:.3f} mrad"
    if cause["effect"] == "static_torque":
        q = f"q{cause.get('joint') or ''}"
        return (f"A sin {q} + B cos {q}: A = {p['sin_amplitude'] / 1e3:.2f}, "
                f"B = {p['cos_amplitude'] / 1e3:.2f} kN m "
                f"(amplitude {p['amplitude'] / 1e3:.1f})")
    if cause["effect"] == "friction":
        return (f"Coulomb {p['coulomb_pos_delta']:+.0f} ± {u.get('coulomb_pos_delta', 0):.0f} / "
                f"{p['coulomb_neg_delta']:+.0f} ± {u.get('coulomb_neg_delta', 0):.0f} N m")
    return ", ".join(f"{k} = {v:.3g}" for k, v in p.items())


def _kuka_causes(r: dict) -> str:
    fits = sorted(r["diagnoses"])  # "A", "B": the run each diagnosis was fitted on
    rows = {}
    for fit in fits:
        for c in r["diagnoses"][fit]["causes"]:
            key = (c["effect"], c.get("joint") or 0, c.get("channel", ""))
            rows.setdefault(key, {})[fit] = _cause_cell(c)
    return _table(["effect", *(f"run {f}" for f in fits)],
                  [[f"`{e}`" + (f" joint {j}" if j else "") + (f" ({ch} channel)" if ch else ""),
                    *(cells.get(f, "–") for f in fits)]
                   for (e, j, ch), cells in sorted(rows.items())])


def _optimize(r: dict) -> str:
    rows = []
    for k, (s, one) in enumerate(zip(r["sides"], r["single_start"], strict=True)):
        minima = (f"{s['distinct_minima']} distinct minima" if s["distinct_minima"] > 1
                  else f"1 minimum, {s['best_starts']} starts")
        if not s["converged"]:
            minima = "none converged"
        rows.append([f"{k + 1}", f"{s['cost']:.3g} ({minima})", f"{s['peak_speed_m_s']:.3g} m/s",
                     f"{s['duration_s']:.3g} s",
                     f"{one['cost']:.3g}, {one['duration_s']:.3g} s ({one['ipopt_status']})",
                     f"{s['initial_cost']:.3g}"])
    solves = [one["wall_seconds"] for one in r["single_start"]]
    return (_table(["side", "multi-start best cost (m^2 s)", "peak speed", "duration",
                    "single start (thesis-like bell)", "initial guess"], rows)
            + f"\n\nOne side, one start (side 1): {r['one_side_single_start_seconds']:.1f} s "
              f"(the single starts of the sides in the multi-start: {min(solves):.1f}-"
              f"{max(solves):.1f} s); the multi-start, {r['starts']} starts x "
              f"{len(r['sides'])} sides on {r['workers']} workers: {r['wall_seconds']:.0f} s "
              "wall in that run (timings depend on the machine's load).")


def _friction_identification(r: dict) -> str:
    """How far each identified map is from the robot's true friction, per direction."""
    rows = []
    for kind, joints in sorted(r["fit_error"].items()):
        for joint, fit in sorted(joints.items()):
            lo, hi = fit["positive"]["velocity_range_rad_s"]
            rows.append([f"{kind} map", joint.removeprefix("joint_"),
                         *(f"{fit[d]['max_rel_error_pct']:.1f} %" for d in ("positive",
                                                                          "negative")),
                         f"{lo:.2g}-{hi:.2g} rad/s, each way"])
    return _table(["identified friction vs the robot's", "joint", "max error, q̇ > 0",
                   "max error, q̇ < 0", "over"], rows)


def _friction_validation(r: dict, speed: float = 0.5) -> str:
    """Error band of the sinusoids at `speed` (1e-4 rad, encoders), beside the thesis."""
    thesis = r["thesis"]["sine_pd_0.5_encoder_improvement_pct"]
    rows = []
    for joint in sorted({x["joint"] for x in r["sine"]}):
        for controller in ("PD", "PID"):
            band = {x["feedforward"]: x["error_band_rad"] for x in r["sine"]
                    if x["joint"] == joint and x["controller"] == controller
                    and abs(x["speed_rad_s"] - speed) < 1e-12}
            if "none" not in band or "encoder" not in band:
                continue
            quoted = (f"~{thesis[f'joint_{joint}']} %" if controller == "PD"
                      and f"joint_{joint}" in thesis else "almost none")
            rows.append([f"{joint}", controller, f"{1e4 * band['none']:.2f}",
                         f"{1e4 * band['encoder']:.2f}",
                         percent(1 - band["encoder"] / band["none"], sign=False), quoted])
    return _table(["joint", "controller", "no feedforward", "encoder map", "improvement",
                   "thesis improvement"], rows)


def _friction_validation_circle(r: dict) -> str:
    thesis = r["thesis"]["circle_encoder_path_error_m"]
    rows = []
    for travel in sorted({x["travel_time_s"] for x in r["circle"]}):
        err = {x["feedforward"]: x["encoder_max_path_error_m"] for x in r["circle"]
               if x["travel_time_s"] == travel and x["controller"] == "PD"}
        if "none" not in err or "encoder" not in err:
            continue
        quoted = thesis.get(f"{travel:g}")
        rows.append([f"{travel:g} s, PD", length(err["none"]), length(err["encoder"]),
                     f"{length(quoted['none'])} → {length(quoted['with_ff'])}" if quoted
                     else "–"])
    return _table(["circle, max path error at the encoders", "no feedforward", "with the map",
                   "thesis"], rows)


COMPARE_LABELS = {"abb": "ABB MoveL / ABB axis control",
                  "toppra": "Toppra (time-optimal{per_side}) / orbital",
                  "single_start": "single-start optimum / orbital",
                  "multi_start": "multi-start best / orbital"}
COMPARE_THESIS = {"abb": "abb", "multi_start": "orbital_optimized"}  # rows the thesis measured


def _compare(r: dict) -> str:
    rows = []
    durations = r.get("toppra_side_durations_s") or []
    per_side = (f", {min(durations):.2f}-{max(durations):.2f} s per side" if durations else "")
    for row in r["rows"]:
        quoted = r["thesis_measured"].get(COMPARE_THESIS.get(row["generator"], ""), {})
        label = COMPARE_LABELS.get(row["generator"], row["generator"])
        rows.append([label.format(per_side=per_side),
                     *(length(row[k]) for k in ("encoder_max_path_error_m",
                                                "encoder_rms_path_error_m",
                                                "camera_max_path_error_m",
                                                "camera_rms_path_error_m")),
                     (f"{length(quoted['encoder_max_path_error_m'])} / "
                      f"{length(quoted['camera_max_path_error_m'])}") if quoted else ""])
    return _table(["generator / controller", "encoder max", "encoder RMS", "camera max",
                   "camera RMS", "thesis (robot)"], rows)


def _compare_gain(r: dict) -> str:
    """The sentence under the comparison: the orbital + multi-start optimum against ABB at
    the encoders beside the thesis' own ratio, and the camera's spread over every run."""
    enc = "encoder_max_path_error_m"
    rows = {row["generator"]: row for row in r["rows"]}
    thesis = r["thesis_measured"]

    def below(reference, value) -> str:
        return percent(1.0 - value / reference, sign=False)

    cam_rms = [row["camera_rms_path_error_m"] for row in r["rows"]]
    cam_max = [row["camera_max_path_error_m"] for row in r["rows"]]
    return (f"Encoder max path error: orbital + multi-start optimum "
            f"{below(rows['abb'][enc], rows['multi_start'][enc])} below ABB "
            f"(thesis, on the robot: {below(thesis['abb'][enc], thesis['orbital_optimized'][enc])}"
            f"). Camera: every run at {length(min(cam_rms))}-{length(max(cam_rms))} RMS, "
            f"{length(min(cam_max))}-{length(max(cam_max))} max.")


def _minutes(seconds) -> str:
    if _missing(seconds):
        return "–"
    whole = round(seconds)  # rounded before splitting: 479.7 s is 8 min 0 s, not 7 min 60 s
    return f"{whole // 60} min {whole % 60} s"


def _study_wall_time(r: dict) -> str:
    """`make study` from a fresh clone (figures/study_results.measure_study_wall_time)."""
    load = r["load_average_1min"]
    parts = sorted(r["parts_wall_seconds"].items(), key=lambda kv: -kv[1])
    rows = [["`make study` from a fresh clone, setup included"
             + ("" if r["complete"] else f" (stopped at the {r['timeout_s']:.0f} s limit)"),
             _minutes(r["wall_seconds"])],
            ["of which setup (venv, pip install)", _minutes(r["setup_seconds"])],
            ["1-minute load average during the run (mean / max)",
             f"{load['mean']:.1f} / {load['max']:.1f} on {r['cores']} cores"],
            ["CPU of all its processes, setup included",
             _minutes(r.get("cpu_seconds")) if r["complete"] else "– (run incomplete)"],
            [f"the same over {r['cores']} cores: the least wall time this work can take",
             _minutes(r.get("cpu_bound_seconds")) if r["complete"] else "– (run incomplete)"]]
    stick = r.get("bare_plant_10s_cpu_seconds")
    if stick:
        rows.append(["the machine's speed: the bare plant stepping 10 s, CPU, best of 3 "
                     "(before / after)", f"{stick['before']:.2f} s / {stick['after']:.2f} s"])
    loaded = r.get("bare_plant_10s_cpu_seconds_two_at_once")
    if loaded:
        rows.append(["the same on both cores at once, their mean (before / after)",
                     f"{loaded['before']:.2f} s / {loaded['after']:.2f} s"])
    if r.get("cpu_steal_share") is not None:
        rows.append(["of the machine's CPU time during the run, taken by other virtual machines "
                     "(steal time)", f"{100 * r['cpu_steal_share']:.0f} %"])
    # A part's CPU (its own process's and its cases') where the run recorded it: the
    # parts share the cores, so their wall times overlap.
    cpu = r.get("parts_cpu_seconds") or {}
    rows += [[f"part `{name}`" + (" (failed)" if name in r["failed"] else ""),
              _minutes(sec) + (f" wall, {_minutes(cpu[name])} CPU" if name in cpu else "")]
             for name, sec in parts]
    return _table(["study wall time", "value"], rows)


def _fidelity(r: dict) -> str:
    from cornerlab.fidelity.fidelity_table import markdown

    return markdown(r["rows"])


RENDERERS: dict[str, Callable[[dict], str]] = {
    "study_square_abb": _square_abb,
    "study_diagnosis_lab_twin": _diagnosis_lab_twin,
    "study_thesis_puzzle": _thesis_puzzle,
    "study_thesis_puzzle.causes": _thesis_puzzle_causes,
    "study_kuka_kr300": _kuka_kr300,
    "study_kuka_kr300.causes": _kuka_causes,
    "study_optimize": _optimize,
    "study_friction_identification": _friction_identification,
    "study_friction_validation": _friction_validation,
    "study_friction_validation.circle": _friction_validation_circle,
    "study_compare": _compare,
    "study_compare.gain": _compare_gain,
    "study_wall_time": _study_wall_time,
    "study_fidelity": _fidelity,
}


# -- README blocks ------------------------------------------------------------------------
# Benchmarks' and measurement commands' files (not study parts).
RENDERERS.update(MEASUREMENT_RENDERERS)


def render_block(name: str, folder: Path | None = None) -> str:
    """The generated text between the markers of NAME (newline-terminated)."""
    if name not in RENDERERS:
        raise ValueError(f"README marker results:{name}: no renderer for it in "
                         f"figures/readme_tables.py (known: {', '.join(RENDERERS)})")
    file = name.split(".")[0]
    path = Path(folder or RESULTS_DIR) / f"{file}.json"
    if not path.is_file():
        raise FileNotFoundError(f"README marker results:{name}: no results file {path} "
                                "(run the command that measures it)")
    document = read_results(file, folder=folder)
    try:
        body = RENDERERS[name](document["results"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{path}: field {exc} missing or malformed for the README table "
                         f"{name}") from None
    machine = document.get("machine") or {}
    load = (f", load average {machine['load_average']:g} on {machine.get('cores')} cores"
            if "load_average" in machine else "")
    source = (f"<sub>From `docs/results/{file}.json`, written by `{document['command']}` on "
              f"{document['date'][:10]}{load}.</sub>")
    return f"{body}\n\n{source}\n"


def update_text(text: str, folder: Path | None = None, where: str = "README.md") -> str:
    """``text`` with every results block regenerated; markers are checked for balance."""
    out, pos = [], 0
    for match in OPEN.finditer(text):
        if match.start() < pos:
            line = text.count("\n", 0, match.start()) + 1
            raise ValueError(f"{where} line {line}: results:{match.group(1)} opens inside "
                             "another results block")
        name = match.group(1)
        close = CLOSE.format(name=name)
        end = text.find(close, match.end())
        if end < 0:
            line = text.count("\n", 0, match.start()) + 1
            raise ValueError(f"{where} line {line}: results:{name} is never closed ({close})")
        out += [text[pos:match.end()], "\n", render_block(name, folder)]
        pos = end
    out.append(text[pos:])
    return "".join(out)


def block_names(text: str) -> list[str]:
    return [m.group(1) for m in OPEN.finditer(text)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cornerlab.figures.readme_tables",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if README differs from the results files")
    parser.add_argument("--readme", type=Path, default=README)
    parser.add_argument("--results", type=Path, default=None,
                        help=f"folder of the results files (default {RESULTS_DIR})")
    args = parser.parse_args(argv)
    try:
        text = args.readme.read_text(encoding="utf-8")
        new = update_text(text, args.results, where=str(args.readme))
    except (ValueError, OSError) as exc:
        print(f"readme_tables: error: {exc}", file=sys.stderr)
        return 2
    if new == text:
        print(f"{args.readme}: {len(block_names(text))} results tables up to date")
        return 0
    if args.check:
        stale = [n for n in block_names(text)
                 if update_text(_only_block(text, n), args.results) != _only_block(text, n)]
        print(f"{args.readme}: results tables differ from docs/results: {', '.join(stale)} "
              "(run python -m cornerlab.figures.readme_tables)", file=sys.stderr)
        return 1
    from cornerlab.runs.atomic import write_text_atomic

    write_text_atomic(args.readme, new)
    print(f"{args.readme}: rewrote {len(block_names(text))} results tables")
    return 0


def _only_block(text: str, name: str) -> str:
    start = text.index(f"<!-- results:{name} -->")
    close = CLOSE.format(name=name)
    return text[start:text.index(close, start) + len(close)]


if __name__ == "__main__":
    sys.exit(main())
