"""README tables of the results files that benchmarks and measurement commands write
(not study parts): the benchmarks, the detection sweep, the diagnosis' trust examples,
the drive-settings coverage and issue 12's inertial tables. Registered into
`figures/readme_tables.RENDERERS` (imported at the end of that module)."""

from __future__ import annotations

from cornerlab.figures.formats import _missing, _table, percent
from cornerlab.identification.inertial.report_tables import TABLES as INERTIAL_TABLES


def _s(seconds, digits: int = 1) -> str:
    return "–" if _missing(seconds) else f"{seconds:.{digits}f} s"


def _x(value, digits: int = 1) -> str:
    return "–" if _missing(value) else f"{value:.{digits}f}×"


def _load(machine: dict) -> str:
    loads = machine.get("load_average_1_5_15_min") or [None]
    return "–" if _missing(loads[0]) else f"{loads[0]:.1f}"


def _benchmarks(r: dict) -> str:
    """`make bench`: ratios measured in one run (CPU seconds beside wall seconds, because
    the machine's load is recorded and was not always idle)."""
    sq = r["square"]["rows"]
    at = " / ".join(f"{row['simulated_seconds']:.0f}" for row in sq)
    opt = r["optimization"]
    diag = r["diagnosis"]
    rows = [
        [f"square, simulated s per CPU s, {at} s runs (goal ≥ 30)",
         " / ".join(_x(row["square_real_time_factor_cpu"]) for row in sq)],
        [f"square, simulated s per wall s, {at} s runs",
         " / ".join(_x(row["square_real_time_factor"]) for row in sq)],
        [f"square / bare plant stepping the same time, CPU, {at} s (goal ≤ 1.5)",
         " / ".join(_x(row["square_over_bare_plant_cpu"], 2) for row in sq)],
        ["motion generator, one side, one start: CPU / wall (goal ≤ 3 s)",
         f"{_s(opt['one_side_cpu_seconds'])} / {_s(opt['one_side_wall_seconds'])} "
         f"(IPOPT: {opt['one_side_ipopt_status']})"],
        [f"multi-start, {opt['multi_start_starts']} starts × {opt['multi_start_sides']} sides "
         f"on {opt['multi_start_workers']} {opt['multi_start_engine']} workers, wall "
         "(goal ≤ 120 s)", _s(opt["multi_start_wall_seconds"], 0)],
        ["diagnosis of a " + " / ".join(f"{d['run_seconds']:.1f}" for d in diag)
         + " s lab-twin run: CPU (goal ≤ 5 s for 10 s)",
         " / ".join(_s(d["diagnosis_cpu_seconds"]) for d in diag)],
        ["the same, wall", " / ".join(_s(d["diagnosis_wall_seconds"]) for d in diag)],
        ["the same with the causes refined by replay: CPU (goal ≤ 20 s for 10 s); replays",
         " / ".join(_s(d.get("refined_diagnosis_cpu_seconds")) for d in diag) + "; "
         + " / ".join(str(d.get("refinement_replays", "–")) for d in diag)],
        ["machine: cores; 1-minute load average at start / end",
         f"{r['machine_at_start']['cores']}; {_load(r['machine_at_start'])} / "
         f"{_load(r['machine_at_end'])}"],
    ]
    return _table(["measure", "value"], rows)


def _profile_square(r: dict) -> str:
    """benchmarks/profile_square.py: each system's Python per plant step, then the
    framework's floor under the square (what the square would cost with its Python doing
    no work)."""
    rows = [[row["callback"], "" if row["calls"] is None else str(row["calls"]),
             f"{row['us_per_plant_step']:.1f}", f"{100 * row['share']:.0f} %"]
            for row in r["rows"]]
    table = _table(["where the square's CPU goes (one instrumented run)", "calls",
                    "µs per plant step", "share"], rows)
    floor = [[f["level"], f"{f['cpu_seconds']:.3f} s", _x(f["over_bare_plant"], 2)]
             for f in r.get("floor", [])]
    floor.append(["the square", f"{r['square_cpu_seconds_uninstrumented']:.3f} s",
                  _x(r["square_over_bare_plant_cpu"], 2)])
    return (table + "\n\n" + _table(
        [f"floor under the square, {r['simulated_seconds']:.2f} simulated s (best of "
         f"{r['repeats']}, CPU)", "CPU", "/ bare plant (goal ≤ 1.5)"], floor))


def _rate(value) -> str:
    # One decimal: a rate just under its goal must not round up to it.
    return "–" if _missing(value) else f"{100 * value:.1f} %"


def _detection_sweep(r: dict) -> str:
    sweep = r["sweep"]
    forms = sweep["per_form"]
    rows = []
    for label, key, goal in (("catalog forms", "catalog", "detection ≥ 95 %"),
                             ("independent truths", "independent", "detection ≥ 85 %"),
                             ("outside every catalog", "outside", "flagged, not misnamed ≥ 90 %"),
                             ("null runs", "null", "false positives ≤ 5 %")):
        f = forms.get(key, {})
        rows.append([label, str(f.get("cases", 0)), str(f.get("failed", 0)),
                     _rate(f.get("detection_rate")), _rate(f.get("wrong_name_rate")),
                     _rate(f.get("aliased_rate")), _rate(f.get("unexplained_flag_rate")),
                     _rate(f.get("false_positive_rate")), _rate(f.get("calibration")), goal])
    rows.append(["all", str(sweep["cases"]), str(sweep["failed"]),
                 _rate(sweep["detection_rate"]), _rate(sweep["wrong_name_rate"]),
                 _rate(sweep["aliased_rate"]), _rate(sweep["unexplained_flag_rate"]),
                 _rate(sweep["false_positive_rate"]), _rate(sweep["calibration"]),
                 "calibration ≥ 90 %"])
    table = _table(["truth form", "cases", "failed", "detected", "wrong name", "aliased only",
                    "flagged unexplained", "false positive", "within 2σ", "goal"], rows)
    sc = r.get("scaling") or {}
    scale = (f"\n\nScale-out: the same {sc['cases']} cases in {_s(sc['wall_seconds_1_worker'], 0)}"
             f" on 1 worker and {_s(sc['wall_seconds_2_workers'], 0)} on 2 "
             f"({sc['speedup_2_over_1']:.2f}×; goal ≥ 1.8×); null runs left something "
             f"unexplained in {_rate(sweep.get('null_unexplained_rate'))}; median case "
             f"{_s(sweep['median_case_seconds'], 0)} on {sweep['workers']} {sweep['engine']} "
             "workers.") if sc else ""
    if sweep.get("wall_seconds"):
        scale += ("\n\n" if not scale else " ") + (
            f"All {sweep['cases']} cases on {sweep['workers']} workers: "
            f"{_s(sweep['wall_seconds'], 0)} (goal ≤ 15 min).")
    stick = sweep.get("bare_plant_10s_cpu_seconds")
    if stick:
        scale += (" The machine's speed, the bare plant stepping 10 s (CPU, best of 3): "
                  f"{stick['before']:.2f} s before the sweep, {stick['after']:.2f} s after")
        loaded = sweep.get("bare_plant_10s_cpu_seconds_two_at_once")
        scale += (f"; on both cores at once {loaded['before']:.2f} s and "
                  f"{loaded['after']:.2f} s." if loaded else ".")
    if sweep.get("cpu_steal_share") is not None:
        stolen = 100 * sweep["cpu_steal_share"]
        scale += (f" Of the machine's CPU time during the sweep, {stolen:.0f} % went to other "
                  "virtual machines (steal time).")
    return table + scale


def _pooled_sweeps(r: dict) -> str:
    """benchmarks/pool_detection_sweeps.py: issue 11's rate goals over several seeds."""
    seeds = [str(s) for s in r["seeds"]]
    rows = []
    for g in r["goals"]:
        sign = "≥" if g["sense"] == "at least" else "≤"
        low, high = g["interval_95"]
        rows.append([g["goal_name"]]
                    + [_rate(g["per_seed"][s]["rate"]) for s in seeds]
                    + [f"{g['successes']} / {g['cases']}", _rate(g["rate"]),
                       f"{_rate(low)} – {_rate(high)}", f"{sign} {100 * g['goal']:.0f} %",
                       ("yes" if g["met"] else "no") + ", "
                       + ("with 95 % confidence" if g["met_with_95_confidence"]
                          else "not with 95 % confidence")])
    table = _table(["goal"] + [f"seed {s}" for s in seeds]
                   + ["pooled", "rate", "95 % interval", "goal", "met"], rows)
    walls = ", ".join(f"seed {s} {_s(r['wall_seconds'][s], 0)}" for s in seeds)
    table += (f"\n\nWall time of each seed's {r['cases'][seeds[0]]} cases on 2 workers "
              f"(goal ≤ 900 s): {walls}.")
    if "per_effect" not in r:  # pools written before they kept the truths' counts
        return table

    def counted(pair):
        return f"{pair[0]} / {pair[1]}" if pair[1] else "–"

    rows = [[f"`{name}`", e["form"], counted(e["detected"] if e["form"] != "outside"
                                             else e["flagged"]), counted(e["within_2_sigma"])]
            for name, e in r["per_effect"].items() if e["form"] in ("independent", "outside")]
    return table + "\n\n" + _table(["truth (pooled)", "form", "named, right joint (outside: "
                                    "flagged, not misnamed)", "within 2σ"], rows)


def _gap_gear_scan(r: dict) -> str:
    """benchmarks/gap_gear_scan.py: a sweep case's gap replayed on gears of several
    stiffnesses, and the gap cases of fresh sweeps with and without the gear choice."""
    def stiffness(k):
        return f"{k:,.0f}".replace(",", " ")

    h = r["hidden"]
    rows = [[row["form"], stiffness(row["stiffness_n_m_per_rad"]),
             f"{row['fast_band_fit_rms_n_m']:.3g}", f"{row['fast_band_all_rms_n_m']:.3g}"]
            for row in r["replays"]]
    rows.append(["no gap (the belief)", "–", f"{r['nominal_fast_band_fit_rms_n_m']:.3g}", "–"])
    table = _table([f"seed {r['seed']} case {r['case']} ({r['experiment']}): hidden "
                    f"{h['width_rad'] * 1e3:.3f} mrad gap on joint {h['joint']}, gear "
                    f"{stiffness(h['stiffness_n_m_per_rad'])} N m/rad; replayed on",
                    "gear (N m/rad)", f"torque above {r['cutoff_hz']:g} Hz, fitting rows "
                    "(N m RMS)", "all rows (N m RMS)"], rows)
    named = "; ".join(
        f"`{c['effect']}`" + (f" joint {c['joint']}" if c.get("joint") else "")
        + (f" on the {stiffness(c['gap_gear']['chosen_n_m_per_rad'])} N m/rad gear"
           if c.get("gap_gear") else "") for c in r["diagnosis"]) or "nothing"
    z = r["width_error_in_sigma"]
    text = table + (f"\n\nThe case's diagnosis names {named}"
                    + (f"; the width is {z:+.1f}σ from the hidden one." if z is not None
                       else "."))
    g = r.get("gear_choice")
    if g:
        seeds = ", ".join(str(s) for s in g["seeds"])
        rows = [[label, f"{g[key]['detected']} / {g['gap_cases'] - len(g['failed'])}",
                 f"{g[key]['within_2_sigma']} / {g[key]['calibrated']}"]
                for key, label in (("with_choice", "the gear chosen (the sweep's diagnosis)"),
                                   ("catalog_gear", "the catalog's gear only"))]
        text += ("\n\n" + _table([f"the {g['gap_cases']} gap cases of seeds {seeds}",
                                   "named, right joint", "widths within 2σ"], rows)
                 + f"\n\nThe gear moved in {g['gear_moved']} of them; the verdict changed "
                   f"in {g['verdict_changed']}"
                 + (f"; {len(g['failed'])} failed" if g["failed"] else "") + ".")
    return text


def _cause(c: dict) -> str:
    joint = f" joint {c['joint']}" if c.get("joint") else ""
    params = ", ".join(f"{k} = {v:.4g} ± {c['uncertainty'].get(k, float('nan')):.2g}"
                       for k, v in c["parameters"].items())
    return f"`{c['effect']}`{joint}: {params}"


def _member(m: dict) -> str:
    return f"`{m['effect']}`" + (f" joint {m['joint']}" if m.get("joint") else "")


def _diagnosis_examples(r: dict) -> str:
    """The alias group and the unexplained residual measured by diagnosis/trust_examples."""
    a = r["alias"]
    hidden = a["hidden"]
    rows = [["hidden", f"`{hidden['effect']}` joint {hidden['joint']}: "
                       f"{hidden['zero_offset'] * 1e3:.2f} mrad (square run)"],
            ["named", "; ".join(_cause(c) for c in a["causes"]) or "nothing"]]
    for group in a["aliases"]:
        rows.append(["alias group", ", ".join(_member(m) for m in group["members"])
                     + f"; preferred {_member(group['preferred'])}"])
        rows.append(["separating experiment", group["separating_experiment"]])
    for rej in a["rejected"]:
        rows.append([f"rejected {_member(rej)}", rej["reason"]])
    rows.append([f"gain ({a['gain_kind']})", ", ".join(
        f"{k} {percent(v)}" for k, v in sorted(a["gain"].items()))])
    u = r["unexplained"]
    h = u["hidden"]
    rows.append(["hidden (outside every catalog)",
                 f"`{h['name']}` joint {h['joint']}: {h['magnitude']:g} N m, period "
                 f"{h['period_rad']:.4f} rad of joint {h['joint']}"])
    rows.append(["named", "; ".join(_cause(c) for c in u["causes"]) or "nothing"])
    for e in u["unexplained"]:
        if e["channel"] != "dynamics":
            continue
        per = e["character"].get("periodic_in_position") or {}
        what = (f"periodic in joint {per['joint']}'s position, period "
                f"{per['period_rad']:.4f} rad (R² {per['r2']:.2f})" if per.get("periodic")
                else "not periodic in any joint's position")
        rows.append([f"unexplained: {e['channel']} joint {e['joint']}",
                     f"RMS {e['rms']:.3g} N m = {e['ratio']:.1f}× its noise; {what}"])
    others = sorted({(e["channel"], e["joint"] or 0) for e in u["unexplained"]
                     if e["channel"] != "dynamics"})
    if others:
        rows.append(["also unexplained", ", ".join(
            f"{c} joint {j}" if j else c for c, j in others)])
    return _table(["diagnosis", "report"], rows)


def _drive_estimation(r: dict) -> str:
    names = {"reference_delay_samples": ("reference delay", "samples"),
             "computation_delay_samples": ("computation delay", "samples"),
             "hidden_ki_1": ("hidden Ki, joint 1", ""), "hidden_ki_2": ("hidden Ki, joint 2", ""),
             "hidden_ki_3": ("hidden Ki, joint 3", "")}
    rows = [[label, _rate(r[key]["within_2_sigma"]), f"{r[key]['rms_error_in_sigma']:.2f}",
             f"{r[key]['median_sigma']:.3g} {unit}".strip()]
            for key, (label, unit) in names.items() if key in r]
    return _table([f"drive setting ({r['completed']} of {r['seeds']} drawn lab drives)",
                   "within 2σ", "RMS error / σ", "median σ"], rows)


def _cluster_housekeeping(r: dict) -> str:
    """benchmarks/cluster_housekeeping.py: Dask's own CPU on a local cluster of 2 workers,
    with Dask's defaults and with the engine's settings, two legs each."""
    def idle(leg):
        return " / ".join(percent(x, sign=False) for x in r[leg]["idle_share_of_one_core"])

    def scheduler(leg):
        return " / ".join(_s(x["scheduler_process"], 2) for x in r[leg]["idle_cpu_seconds"])

    rows = [[label, idle(leg), scheduler(leg), _s(r[leg]["busy_run_cpu_seconds_mean"], 3)]
            for leg, label in (("defaults", "Dask's defaults"),
                               ("engine", "the engine's (`QUIET_HOUSEKEEPING`)"))]
    return _table(["local cluster, 2 workers", "idle: CPU of all its processes, share of "
                   "one core (two legs)", f"idle: the scheduler's process, CPU over "
                   f"{r['idle_seconds']:g} s", "busy: a worker's CPU for the bare plant's "
                   f"10 s, both workers at once (mean of {2 * 2 * r['runs_per_worker']})"],
                  rows)


def _derivative_filter(r: dict) -> str:
    """benchmarks/derivative_filter.py: each derivative filter's share of a pulse's
    acceleration, its noise, and the null run's torque scale it gives."""
    null = r["null_run"]
    rows = []
    for name, f in r["pulses"].items():
        scale = null["filters"][name]["torque_scale_joints_1_3"]
        rows.append([name, " / ".join(f"{100 * g:.1f} %" for g in f["acceleration_scale"]),
                     f"{f['noise_gain_over_cubic_15']:.2f}×",
                     " / ".join(f"{k:.4f}" for k in scale)])
    seconds = " / ".join(f"{s:g}" for s in next(iter(r["pulses"].values()))["pulse_seconds"])
    return _table(["Savitzky-Golay filter", f"acceleration kept of a {seconds} s "
                   "minimum-jerk pulse", "acceleration noise (× the default's)",
                   f"null run (seed {null['seed']} case {null['case']}, {null['experiment']}): "
                   "logged torque's scale on the model torque, joints 1 / 2 / 3"], rows)


RENDERERS = {"benchmarks": _benchmarks, "detection_sweep": _detection_sweep,
             "detection_sweep_seed4": _detection_sweep, "detection_sweep_seed5": _detection_sweep,
             "detection_sweep_seed6": _detection_sweep, "detection_sweep_seed7": _detection_sweep,
             "detection_sweep_seed8": _detection_sweep, "detection_sweep_seed9": _detection_sweep,
             "profile_square": _profile_square, "diagnosis_examples": _diagnosis_examples,
             "drive_estimation": _drive_estimation, "detection_sweep_pooled": _pooled_sweeps,
             "detection_sweep_pooled_13_15": _pooled_sweeps,
             "detection_sweep_pooled_16_18": _pooled_sweeps,
             "detection_sweep_pooled_19_21": _pooled_sweeps,
             "detection_sweep_pooled_22_24": _pooled_sweeps,
             "detection_sweep_pooled_25_27": _pooled_sweeps,
             "detection_sweep_pooled_28_30": _pooled_sweeps,
             "derivative_filter": _derivative_filter, "gap_gear_scan": _gap_gear_scan,
             "cluster_housekeeping": _cluster_housekeeping, **INERTIAL_TABLES}
