"""README's tables are the committed results files' numbers (figures/readme_tables.py)."""

import json

import pytest

from cornerlab.figures import readme_tables as rt
from cornerlab.figures.results_file import read_results, write_results
from cornerlab.figures.study_results import publish_study_part

KUKA = {"scores": {"A->B": {"gain": {"torque": 0.594, "link": 0.2104, "encoder": 0.0061}},
                   "B->A": {"gain": {"torque": 0.5612, "link": 0.16, "encoder": None}}}}


def test_readme_equals_what_the_results_files_give(capsys):
    assert rt.main(["--check"]) == 0, capsys.readouterr().err
    text = rt.README.read_text(encoding="utf-8")
    for name in rt.block_names(text):  # every block names its file, command and date
        doc = read_results(name.split(".")[0])
        assert f"`docs/results/{doc['name']}.json`, written by `{doc['command']}`" in text


def test_a_block_is_regenerated_from_its_file_and_check_catches_a_stale_one(tmp_path):
    write_results("study_kuka_kr300", KUKA, command="cornerlab study --part kuka_kr300",
                  folder=tmp_path)
    readme = tmp_path / "README.md"
    stale = ("intro\n<!-- results:study_kuka_kr300 -->\n| old | table |\n"
             "<!-- /results:study_kuka_kr300 -->\nafter\n")
    readme.write_text(stale, encoding="utf-8")
    argv = ["--readme", str(readme), "--results", str(tmp_path)]
    assert rt.main([*argv, "--check"]) == 1
    assert readme.read_text(encoding="utf-8") == stale  # --check never writes
    assert rt.main(argv) == 0
    text = readme.read_text(encoding="utf-8")
    assert text.startswith("intro\n") and text.endswith("<!-- /results:study_kuka_kr300 -->"
                                                       "\nafter\n")
    # 1 - RMS ratio as whole percent from 10 %, one decimal below; a missing gain is a dash
    assert "| B → A | **+56 %** | +16 % | – |" in text
    assert "| A → B | **+59 %** | +21 % | +0.6 % |" in text
    assert "written by `cornerlab study --part kuka_kr300`" in text
    assert rt.main([*argv, "--check"]) == 0


def test_bad_markers_and_missing_files_are_named(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- results:study_kuka_kr300 -->\nno end\n", encoding="utf-8")
    assert rt.main(["--readme", str(readme), "--results", str(tmp_path), "--check"]) == 2
    err = capsys.readouterr().err
    assert "line 2" in err and "never closed" in err
    readme.write_text("<!-- results:study_kuka_kr300 -->\n<!-- /results:study_kuka_kr300 -->\n",
                      encoding="utf-8")
    assert rt.main(["--readme", str(readme), "--results", str(tmp_path)]) == 2
    assert "study_kuka_kr300.json" in capsys.readouterr().err
    readme.write_text("<!-- results:nobody -->\n<!-- /results:nobody -->\n", encoding="utf-8")
    assert rt.main(["--readme", str(readme), "--results", str(tmp_path)]) == 2
    assert "no renderer" in capsys.readouterr().err


def test_number_formats():
    assert rt.length(332.4e-6) == "332 µm" and rt.length(1.1e-3) == "1.1 mm"
    assert rt.length(None) == "–"
    assert rt.percent(0.9312) == "+93 %" and rt.percent(-0.003) == "-0.3 %"


def test_the_study_publishes_its_parts_but_not_a_skip(tmp_path):
    results = tmp_path / "docs" / "results"
    results.mkdir(parents=True)
    path = publish_study_part("kuka_kr300", KUKA, command="cornerlab study", folder=results)
    assert json.loads(path.read_text())["results"] == KUKA
    assert publish_study_part("kuka_kr300", {"skipped": "no data"}, folder=results) is None
    assert json.loads(path.read_text())["results"] == KUKA  # the measured file stays
    # an installed package has no docs/ beside it: nothing is written
    assert publish_study_part("x", KUKA, folder=tmp_path / "nowhere" / "results") is None
    assert not (tmp_path / "nowhere").exists()


@pytest.mark.parametrize("name", sorted(rt.RENDERERS))
def test_every_renderer_names_a_study_part_or_a_command(name):
    from cornerlab.studies import PARTS

    base = name.split(".")[0]
    if base.startswith("study_"):
        # study_wall_time: the whole study's (figures/study_results.measure_study_wall_time)
        assert base.removeprefix("study_") in {p for p, _ in PARTS} | {"wall_time"}
    else:  # a benchmark's or a measurement command's file, which records that command
        doc = read_results(base)
        assert doc["command"].strip() and doc["date"], doc


def test_minutes_round_before_splitting():
    """479.7 s is 8 min 0 s (the 2026-12-21 study table read "7 min 60 s")."""
    from cornerlab.figures.readme_tables import _minutes

    assert _minutes(479.7) == "8 min 0 s"
    assert _minutes(665.6) == "11 min 6 s"
    assert _minutes(59.4) == "0 min 59 s"
    assert _minutes(None) == "–"


def test_a_results_file_says_which_processor_and_packages_measured_it(tmp_path):
    """Figures of the same code moved between two processors (2026-12-22: an encoder
    count in the square, the multi-start's minima): each file names both."""
    from importlib.metadata import version

    write_results("probe", {"x": 1.0}, command="probe", folder=tmp_path)
    machine = read_results("probe", folder=tmp_path)["machine"]
    assert machine["cpu"] and machine["cpu"] != "unknown"
    assert machine["packages"]["drake"] == version("drake")
    assert machine["packages"]["numpy"] == version("numpy")
    assert set(machine["packages"]) >= {"drake", "numpy", "scipy", "matplotlib", "distributed"}


def test_a_results_file_says_which_commit_measured_it_and_whether_its_code_was_modified(
        tmp_path):
    """A change under docs/, to README.md or to benchmarks/results.json is what
    measurements write, not code."""
    import subprocess

    from cornerlab.figures.results_file import code_version, code_version_of

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c",
                        "user.email=t@example.com", *args], check=True, capture_output=True)

    assert code_version_of(tmp_path) is None  # not a checkout
    git("init", "-q")
    (tmp_path / "docs").mkdir()
    (tmp_path / "benchmarks").mkdir()
    for name in ("law.py", "README.md", "docs/figure.json", "benchmarks/results.json"):
        (tmp_path / name).write_text("a\n")
    git("add", ".")
    git("commit", "-q", "-m", "one")
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    assert code_version_of(tmp_path) == {"commit": head, "modified": False}
    (tmp_path / "README.md").write_text("b\n")
    (tmp_path / "docs" / "figure.json").write_text("b\n")
    (tmp_path / "benchmarks" / "results.json").write_text("b\n")  # make bench's copy
    (tmp_path / "new_untracked.py").write_text("b\n")
    assert code_version_of(tmp_path) == {"commit": head, "modified": False}
    (tmp_path / "law.py").write_text("b\n")
    assert code_version_of(tmp_path) == {"commit": head, "modified": True}
    (tmp_path / "inner").mkdir()
    assert code_version_of(tmp_path / "inner") is None  # inside someone else's checkout
    write_results("probe", {"x": 1.0}, command="probe", folder=tmp_path)
    assert read_results("probe", folder=tmp_path)["code"] == code_version()
