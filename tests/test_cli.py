"""The command line: instant help, JSON outputs, clear errors, rendering."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cornerlab.cli import main


def test_help_does_not_import_pydrake():
    # `cornerlab --help` must answer at once: nothing heavy is imported at start-up.
    code = ("import sys, cornerlab.cli as c; c.build_parser().format_help(); "
            "print('pydrake' in sys.modules, 'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_fk_prints_the_three_points(capsys):
    from cornerlab.kinematics.forward import forward_points
    from cornerlab.models.robot_params import default_robot

    q = [0.1, 0.9, 0.6, 0.2, -1.5, 0.3]
    assert main(["kinematics", "fk", "--q", ",".join(map(str, q))]) == 0
    got = json.loads(capsys.readouterr().out)
    expected = forward_points(default_robot(), q)
    for key in ("flange", "wrist_center", "tool"):
        np.testing.assert_allclose(got[key], expected[key], atol=1e-15)


def test_ik_round_trip_and_errors(capsys):
    assert main(["kinematics", "ik", "--xyz", "0.45,0,0.13"]) == 0
    solutions = json.loads(capsys.readouterr().out)["solutions"]
    assert any(s["within_limits"] for s in solutions)
    assert main(["kinematics", "ik", "--xyz", "3,0,0"]) == 2
    assert "unreachable" in capsys.readouterr().err
    assert main(["kinematics", "fk", "--q", "0,3,0,0,0,0"]) == 2
    assert "joint 2" in capsys.readouterr().err


def test_render_list_and_dot_fallback(tmp_path, capsys, monkeypatch):
    assert main(["render", "--list"]) == 0
    assert "square_abb" in capsys.readouterr().out
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)  # no Graphviz
    assert main(["render", "square_abb", "--out", str(tmp_path / "g.svg")]) == 0
    assert "wrote the .dot source" in capsys.readouterr().out
    text = (tmp_path / "g.dot").read_text()
    assert "axis_computer" in text and "camera" in text and "digraph" in text


@pytest.mark.skipif(__import__("shutil").which("dot") is None, reason="Graphviz not installed")
def test_render_svg(tmp_path):
    assert main(["render", "square_abb", "--out", str(tmp_path / "g.svg")]) == 0
    assert "<svg" in (tmp_path / "g.svg").read_text()


def test_diagnose_refine_reaches_the_diagnosis(tmp_path, monkeypatch, capsys):
    """`cornerlab diagnose --refine` refines by replay (without it, the linear values)."""
    import cornerlab.diagnosis.diagnose as diagnose_module
    from cornerlab.data import LAB_TWIN_RUN, shipped_path

    seen = []

    def fake(runs, out, **kwargs):
        seen.append(kwargs["refine"])
        return {"causes": [{"effect": "delay", "joint": None, "parameters": {"x": 1.0},
                            "parameters_linear": {"x": 0.9}, "refined": True}],
                "aliases": [], "rejected": [], "unexplained": [], "gain": {},
                "gain_kind": "within_run", "refinement": {"replays": 3},
                "extended_model": "m.yaml", "wall_seconds": 1.0}

    monkeypatch.setattr(diagnose_module, "diagnose", fake)
    run = str(shipped_path(LAB_TWIN_RUN, "run"))
    assert main(["diagnose", run, "--out", str(tmp_path / "a"), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["diagnose", run, "--out", str(tmp_path / "b"), "--no-progress",
                 "--refine"]) == 0
    assert seen == [False, True]
    printed = json.loads(capsys.readouterr().out)
    assert printed["causes"][0]["parameters_linear"] == {"x": 0.9}
    assert printed["refinement"] == {"replays": 3}


def test_diagnose_prints_the_report_keys_other_tools_read():
    """`cornerlab diagnose` prints causes, aliases, rejections, what stays unexplained,
    the gain with its kind and the drive estimate (issue: it printed only the old keys)."""
    from cornerlab.cli import diagnosis_summary

    report = {"causes": [{"effect": "delay", "joint": None, "parameters": {"x": 1.0},
                          "uncertainty": {"x": 0.1}, "contribution": {}, "text": "t"}],
              "aliases": [{"members": [], "preferred": None}],
              "rejected": [{"effect": "backlash", "joint": 1, "reason": "rejected: needs b < 0"}],
              "unexplained": [{"channel": "torque", "joint": 1, "rms": 2.0, "noise": 0.2,
                               "ratio": 10.0, "character": {}}],
              "gain": {"camera": 0.5}, "gain_kind": "within_run",
              "drive_settings": {"delays": {"reference_delay_samples": 2.0}, "used": {}},
              "extended_model": "m.yaml", "wall_seconds": 1.0}
    out = diagnosis_summary(report)
    assert out["rejected"] == ["backlash[1]: rejected: needs b < 0"]
    assert out["unexplained"][0]["ratio"] == 10.0 and "character" not in out["unexplained"][0]
    assert out["gain_kind"] == "within_run" and out["causes"][0]["uncertainty"] == {"x": 0.1}
    assert out["drive_settings"]["delays"] == {"reference_delay_samples": 2.0}
