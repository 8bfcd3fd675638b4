"""Bad input never crashes, hangs or lies (issue 14): each case the issue lists, by name.

Readers must end in an error naming file and key/column/row (``RunFormatError``, or the
guarded reader's ``InputFileError``); the CLI in exit 2 with ``cornerlab <command>: error:``
(exit 3 only for a safety stop). Runs come from tests/test_fuzz_runs.py's plausible base run
or from the shipped lab-twin run (data/), copied, so inputs are never touched.
"""

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_fuzz_runs import base_run, digest, time_limit

from cornerlab.cli import main
from cornerlab.runs.contract import RunFormatError
from cornerlab.runs.guarded_read import InputFileError, load_typed, load_yaml_text
from cornerlab.runs.output_folder import MARKER, finite_json_text, output_folder
from cornerlab.runs.run_format import format_csv, read_run, write_run

SHIPPED = Path(__file__).resolve().parents[1] / "data" / "lab_twin_sine" / "run"


@pytest.fixture
def run_dir(tmp_path):
    folder = tmp_path / "run"
    write_run(base_run(), folder)
    return folder


def read_error(folder) -> str:
    before = digest(folder)
    with time_limit(10), pytest.raises(RunFormatError) as info:
        read_run(folder)
    assert digest(folder) == before  # never modified
    return str(info.value)


def set_yaml(folder, key, value):
    """run.yaml with top-level ``key`` (and its indented block) replaced by ``value``."""
    path = folder / "run.yaml"
    lines, skip = [], False
    for ln in path.read_text().splitlines():
        if ln.startswith(f"{key}:"):
            skip = True
        elif skip and not ln.startswith(" "):
            skip = False
        if not skip:
            lines.append(ln)
    path.write_text("\n".join(lines + [f"{key}: {value}"]) + "\n")


def add_extra(folder, key, value):
    path = folder / "run.yaml"
    path.write_text(path.read_text().replace("extra:\n", f"extra:\n  {key}: '{value}'\n"))


def rewrite_axis(folder, **columns):
    run = read_run(folder, validate=False)
    for name, fn in columns.items():
        run.axis[name] = fn(run.axis[name])
    (folder / "axis.csv").write_text(format_csv(run.axis))


def cli(args, capsys):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, err


# -- crashes -------------------------------------------------------------------------------
def test_camera_csv_that_is_a_directory(run_dir):
    (run_dir / "camera.csv").unlink()
    (run_dir / "camera.csv").mkdir()
    assert "camera.csv: run file is a directory" in read_error(run_dir)


@pytest.mark.parametrize("target", ["dir", "/dev/zero"])
def test_robot_model_naming_a_directory_or_a_device(run_dir, target):
    if target == "dir":
        (run_dir / "models").mkdir()
        target = "models"
    set_yaml(run_dir, "robot_model", target)
    msg = read_error(run_dir)
    assert "run.yaml key robot_model" in msg


@pytest.mark.parametrize("key,value", [("reference_delay_samples", "1e12"),
                                       ("computation_delay_samples", "1e6"),
                                       ("controller_period", "4.032e-06")])
def test_drive_settings_that_would_crash_or_hang_the_replay(run_dir, key, value):
    # 1e12 samples crashed pybind; 1e6 delay samples and a period / 1000 made the replay hang.
    add_extra(run_dir, key, value)
    msg = read_error(run_dir)
    assert f"run.yaml key extra.{key}" in msg


def test_set_with_broken_yaml_exits_2(tmp_path, capsys):
    code, err = cli(["square", "--set", "{movel: {speed: ", "--out", tmp_path / "o"], capsys)
    assert code == 2 and err.startswith("cornerlab square: error: --set #1")
    assert "not valid YAML" in err and not (tmp_path / "o").exists()


def test_lab_data_joint_out_of_range_exits_2(tmp_path, capsys):
    code, err = cli(["lab-data", "--experiment", "sine", "--effect", "friction", "--joint", "9",
                     "--seed", "1", "--out", tmp_path / "o"], capsys)
    assert code == 2 and "cornerlab lab-data: error: --joint 9: the robot has joints 1..6" in err


@pytest.mark.parametrize("effect", ["friction", "payload", "backlash"])
def test_lab_data_magnitude_far_beyond_the_draws_exits_2(tmp_path, capsys, effect):
    # 1e300 made the twin's simulation diverge into a NaN error deep in Drake; the limit is
    # 100x the largest magnitude the lab twin draws for the effect (cli.MAGNITUDE_HEADROOM).
    code, err = cli(["lab-data", "--experiment", "sine", "--effect", effect, "--magnitude",
                     "1e300", "--seed", "1", "--out", tmp_path / "o"], capsys)
    assert code == 2 and err.startswith("cornerlab lab-data: error: --magnitude 1e+300")
    assert f"the lab twin draws {effect} up to about" in err and not (tmp_path / "o").exists()


def test_fk_model_that_is_a_directory_exits_2(tmp_path, capsys):
    code, err = cli(["kinematics", "fk", "--q", "0,0,0,0,0,0", "--model", tmp_path], capsys)
    assert code == 2 and "robot parameter file is a directory" in err


# -- hangs ---------------------------------------------------------------------------------
def test_camera_csv_that_is_a_fifo_is_refused_at_once(run_dir):
    (run_dir / "camera.csv").unlink()
    os.mkfifo(run_dir / "camera.csv")
    assert "camera.csv: run file is a FIFO" in read_error(run_dir)


def test_symlink_to_dev_zero_is_refused(run_dir):
    (run_dir / "axis.csv").unlink()
    (run_dir / "axis.csv").symlink_to("/dev/zero")
    assert "axis.csv: run file is a device" in read_error(run_dir)


# -- silent or misleading acceptance --------------------------------------------------------
@pytest.mark.parametrize("link", ["dangling", "loop"])
def test_camera_csv_as_a_broken_symlink_is_an_error_not_no_camera(run_dir, link):
    (run_dir / "camera.csv").unlink()
    (run_dir / "camera.csv").symlink_to(run_dir / ("nowhere" if link == "dangling"
                                                   else "camera.csv"))
    msg = read_error(run_dir)
    assert "camera.csv: run file is a " + ("dangling symbolic link" if link == "dangling"
                                           else "symbolic link loop") in msg


@pytest.mark.parametrize("column", ["qd_hat_2", "tau_3", "tau_ff_1", "kp_1"])
@pytest.mark.parametrize("value", [math.nan, 1e300])
def test_nan_or_huge_in_logged_channels(run_dir, column, value):
    run = base_run()
    if column == "kp_1":
        for j in range(1, 7):
            run.axis[f"kp_{j}"] = np.full(run.t.size, 20.0)
    run.axis[column][7] = value
    write_run(run, run_dir, validate=False, overwrite=True)
    msg = read_error(run_dir)
    assert f"axis.csv column {column} row 8" in msg


@pytest.mark.parametrize("key,value,expect", [
    ("tool_offset", "[0, 0, 50]", "50 m from the flange"),
    ("camera_latency", "-1e6", "camera_latency: -1e+06 s is outside 0..1 s"),
    ("camera_clock", "synchronised", "camera_clock: must be one of own, shared, got "
                                     "'synchronised'"),
    ("gains", "{kp: [.nan, 20, 20, 20, 20, 20]}", "gains.kp: values must be finite"),
    ("gains", "{kp: [1e300, 20, 20, 20, 20, 20]}", "exceeds |gain| <= 1e+06"),
])
def test_implausible_run_yaml_values(run_dir, key, value, expect):
    set_yaml(run_dir, key, value)
    assert expect in read_error(run_dir)


def test_joint_velocities_in_deg_per_s(run_dir):
    # 0.31 rad/s is 18 deg/s: below the old 30 rad/s bound, far above 1.5 x joint 1's 2.62.
    rewrite_axis(run_dir, qd_hat_1=np.degrees)
    msg = read_error(run_dir)
    assert "axis.csv column qd_hat_1" in msg and "velocity limit 2.618 rad/s" in msg


def test_camera_in_decimetres(run_dir):
    cam = read_run(run_dir).camera
    cam.update({c: cam[c] * 10 for c in "xyz"})
    (run_dir / "camera.csv").write_text(format_csv(cam))
    msg = read_error(run_dir)
    assert "camera.csv row" in msg and "beyond" in msg and "the format wants m" in msg


def test_time_and_period_in_ms(run_dir):
    rewrite_axis(run_dir, t=lambda t: t * 1e3)
    set_yaml(run_dir, "period", "4.032")
    assert "key period: 4.032 s is outside 1e-05..0.1 s (ms?" in read_error(run_dir)


def test_underscore_and_duplicate_keys_and_tags_in_run_yaml(run_dir):
    original = (run_dir / "run.yaml").read_text()
    for extra, expect in [("_hidden: 1", "keys starting with _ are not allowed"),
                          ("robot: other", "duplicate key 'robot'"),
                          ("notes: !secret x", "tag !secret is not allowed"),
                          ("bogus: 1", "key bogus: unknown key")]:
        (run_dir / "run.yaml").write_text(original.replace("notes:", f"{extra}\nnotes:", 1))
        assert expect in read_error(run_dir), extra


def test_number_with_underscore_in_a_csv_cell(run_dir):
    lines = (run_dir / "axis.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[1] = "1_5"
    lines[3] = ",".join(cells)
    (run_dir / "axis.csv").write_text("\n".join(lines) + "\n")
    assert "axis.csv column q_ref_1 row 3: '1_5' is not a number" in read_error(run_dir)


def test_number_with_underscore_in_yaml():
    with pytest.raises(InputFileError, match="'1_5' contains '_'"):
        load_yaml_text("speed: 1_5", "--set")


# -- the model path ------------------------------------------------------------------------
def test_robot_model_outside_the_run_folder_is_not_opened(run_dir):
    set_yaml(run_dir, "robot_model", "../../../../etc/passwd")
    msg = read_error(run_dir)
    assert "neither a model name from models/" in msg and "inside the run folder" in msg


def test_robot_model_inside_the_run_folder_is_resolved_there(run_dir, tmp_path, monkeypatch):
    models = Path(__file__).resolve().parents[1] / "models"
    shutil.copy(models / "irb1600.yaml", run_dir / "robot.yaml")
    set_yaml(run_dir, "robot_model", "robot.yaml")
    monkeypatch.chdir(tmp_path)  # not resolved against the working directory
    assert read_run(run_dir).model_path == run_dir / "robot.yaml"


# -- diagnose --------------------------------------------------------------------------------
def short_shipped_run(folder, rows=400):
    """The first ``rows`` samples of the shipped lab-twin run (1.6 s) and its camera."""
    run = read_run(SHIPPED)
    run.axis = {k: v[:rows] for k, v in run.axis.items()}
    keep = run.camera["t"] <= run.t[-1]
    run.camera = {k: v[keep] for k, v in run.camera.items()}
    write_run(run, folder)
    return run


def test_diagnose_unstable_gains_exit_3_with_the_stop_reason(tmp_path, capsys):
    short_shipped_run(tmp_path / "run")
    path = tmp_path / "run" / "run.yaml"
    path.write_text(path.read_text().replace("kp: [20.0,", "kp: [-20.0,"))
    code, err = cli(["diagnose", tmp_path / "run", "--out", tmp_path / "d", "--no-progress"],
                    capsys)
    assert code == 3 and err.startswith("cornerlab diagnose: stopped:")
    assert "tracking error" in err and "unstable gains" in err
    assert not (tmp_path / "d").exists()  # nothing half-written is left


def test_diagnose_camera_clock_not_overlapping(tmp_path, capsys):
    run = short_shipped_run(tmp_path / "run")
    run.camera["t"] = run.camera["t"] + 5.0
    (tmp_path / "run" / "camera.csv").write_text(format_csv(run.camera))
    assert any("does not overlap" in w for w in read_run(tmp_path / "run").warnings)
    code, err = cli(["diagnose", tmp_path / "run", "--out", tmp_path / "d"], capsys)
    assert code == 2 and "camera clock" in err and "does not overlap" in err


@pytest.mark.parametrize("rows", [2, 10])
def test_diagnose_needs_enough_samples(tmp_path, capsys, rows):
    short_shipped_run(tmp_path / "run", rows=rows)
    code, err = cli(["diagnose", tmp_path / "run", "--out", tmp_path / "d"], capsys)
    assert code == 2 and f"{rows} samples" in err and "at least 250 samples" in err


@pytest.mark.parametrize("holdout", ["0", "1", "-0.5", "nan"])
def test_diagnose_holdout_out_of_range(tmp_path, capsys, holdout):
    code, err = cli(["diagnose", SHIPPED, "--holdout", holdout, "--out", tmp_path / "d"],
                    capsys)
    assert code == 2 and "cornerlab diagnose: error: --holdout" in err


def test_nan_never_reaches_json():
    text = finite_json_text(json.dumps({"gain": {"camera": math.nan, "encoder": 0.5},
                                        "rms": [math.inf]}))
    obj = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert obj["gain"] == {"camera": None, "encoder": 0.5} and obj["rms"] == [None]
    assert set(obj["null_reasons"]) == {"gain.camera", "rms[0]"}


# -- output folders -------------------------------------------------------------------------
def test_output_folder_refuses_a_foreign_folder_and_needs_overwrite(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.md").write_text("mine")
    with pytest.raises(FileExistsError, match="not a cornerlab output"):
        with output_folder(foreign, "diagnose", overwrite=True):
            pass
    assert (foreign / "thesis.md").read_text() == "mine"
    out = tmp_path / "out"
    with output_folder(out, "diagnose") as tmp:
        (tmp / "report.json").write_text(json.dumps({"model": str(tmp / "m.yaml")}))
    assert json.loads((out / "report.json").read_text())["model"] == str(out / "m.yaml")
    assert json.loads((out / MARKER).read_text())["command"] == "diagnose"
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        with output_folder(out, "diagnose"):
            pass
    with pytest.raises(FileExistsError, match="is the output of `cornerlab diagnose`"):
        with output_folder(out, "score", overwrite=True):
            pass


def test_a_killed_rerun_leaves_the_old_folder_whole(tmp_path):
    out = tmp_path / "out"
    with output_folder(out, "diagnose") as tmp:
        (tmp / "report.json").write_text("{}\n")
    before = digest(out)
    with pytest.raises(KeyboardInterrupt):
        with output_folder(out, "diagnose", overwrite=True) as tmp:
            (tmp / "extended_model.yaml").write_text("half")
            raise KeyboardInterrupt  # killed mid-run
    assert digest(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_cli_diagnose_refuses_a_used_folder_before_any_work(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "report.json").write_text("{}")
    code, err = cli(["diagnose", SHIPPED, "--out", tmp_path / "d"], capsys)
    assert code == 2 and "is not empty and is not a cornerlab output" in err


# -- messages --------------------------------------------------------------------------------
def test_messages_name_file_and_field(run_dir, tmp_path):
    set_yaml(run_dir, "gains", "[1, 2]")  # was "'list' object has no attribute 'items'"
    assert "run.yaml key gains: expected a mapping, got a list" in read_error(run_dir)
    set_yaml(run_dir, "gains", "{kp: {a: 1}}")
    assert "run.yaml key gains.kp: expected a list, got a mapping" in read_error(run_dir)
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: " + "[" * 2000 + "]" * 2000 + "\n")
    from cornerlab.models.robot_params import RobotParams

    with pytest.raises(InputFileError, match="deep.yaml line 1: nested deeper than"):
        load_typed(RobotParams, path=deep)


def test_fk_with_five_joint_values_exits_2(capsys):
    code, err = cli(["kinematics", "fk", "--q", "0,0,0,0,0"], capsys)
    assert code == 2 and err.startswith("cornerlab kinematics fk: error: --q: q has shape (5,)")


def test_output_folder_update_keeps_the_parts_not_redone(tmp_path):
    # `cornerlab study --part X --overwrite` redoes part X; the other parts' folders stay.
    out = tmp_path / "study"
    with output_folder(out, "study") as tmp:
        for part in ("a", "b"):
            (tmp / part).mkdir()
            (tmp / part / "report.json").write_text(json.dumps({"part": part, "n": 1}))
    with output_folder(out, "study", overwrite=True, update=True) as tmp:
        (tmp / "b" / "report.json").write_text(json.dumps({"part": "b", "n": 2}))
    assert json.loads((out / "a" / "report.json").read_text()) == {"part": "a", "n": 1}
    assert json.loads((out / "b" / "report.json").read_text()) == {"part": "b", "n": 2}


def test_a_stopped_run_may_show_the_instability_that_stopped_it(run_dir):
    # A safety stop's partial run (complete: false) is still written and read: its measured
    # speeds may exceed the limits; the references may not.
    run = base_run()
    run.axis["qd_hat_1"][-1] = 40.0  # rad/s, 15 x joint 1's limit
    run.meta.complete, run.meta.stop_reason = False, "joint 1 tracking error"
    write_run(run, run_dir, overwrite=True)
    assert any("incomplete" in w for w in read_run(run_dir).warnings)
    set_yaml(run_dir, "complete", "true")
    assert "column qd_hat_1 row 60: 40 rad/s exceeds" in read_error(run_dir)
    run.axis["qd_ref_1"][-1] = 40.0
    with pytest.raises(RunFormatError, match="column qd_ref_1 row 60"):
        write_run(run, run_dir, overwrite=True)
