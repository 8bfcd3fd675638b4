"""Committed results files: `docs/results/NAME.json`, written by the command that measured them.

Each file holds `{"name", "command", "date", "machine", "code", "results"}`; README's tables are
generated from these files (never hand-copied), and a test checks that they agree.
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import math
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

RESULTS_DIR = Path(__file__).resolve().parent.parent / "docs" / "results"


def _finite(value):
    """JSON has no NaN or infinity: such values become null (the caller says why nearby)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _finite(value.tolist())
    return value


def command_line() -> str:
    """The command as the user typed it (program name without its folder)."""
    argv = [Path(sys.argv[0]).name] + sys.argv[1:] if sys.argv and sys.argv[0] else []
    return " ".join(shlex.quote(a) for a in argv)


# The packages whose arithmetic the figures rest on: a figure that moves between two runs
# of the same code moved with one of these or with the processor (below).
PACKAGES = ("drake", "numpy", "scipy", "matplotlib", "distributed")


def cpu_model() -> str:
    """The processor's model name (/proc/cpuinfo), or platform.processor() elsewhere.
    Drake and numpy pick vector kernels by processor, so the last bits of a simulation,
    and through an encoder's rounding or an optimizer's path more than the last bits,
    can differ between processors."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def package_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for package in PACKAGES:
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def machine() -> dict:
    """What a results file says about where it was measured."""
    return {"cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "cpu": cpu_model(),
            "packages": package_versions(),
            # timings depend on what else ran: the 1-minute load when written
            "load_average": round(os.getloadavg()[0], 2)}


# What the code is besides the files measurements write: a change there is a change of
# the measured code.
# benchmarks/results.json: `make bench` writes it beside docs/results/benchmarks.json.
WRITTEN_BY_MEASUREMENTS = ("docs", "README.md", "benchmarks/results.json")


@functools.cache
def code_version() -> dict | None:
    """`code_version_of` this package's checkout, taken at the first call: a long
    measurement calls it when it starts (a commit made while it runs is not its code)."""
    return code_version_of(RESULTS_DIR.parent.parent)


def code_version_of(root: Path) -> dict | None:
    """{"commit": the git commit of the checkout at `root`, "modified": whether a tracked
    file outside WRITTEN_BY_MEASUREMENTS differs from it}; None where `root` is not the
    top of a git checkout (an installed wheel, even one in a venv inside a checkout)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                              text=True, timeout=30, check=True).stdout

    try:
        if Path(git("rev-parse", "--show-toplevel").strip()).resolve() != Path(root).resolve():
            return None
        commit = git("rev-parse", "HEAD").strip()
        changed = git("status", "--porcelain", "--untracked-files=no", "--", ".",
                      *(f":!{path}" for path in WRITTEN_BY_MEASUREMENTS))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "modified": bool(changed.strip())}


def write_results(name: str, results: dict, *, command: str | None = None,
                  folder: Path | None = None) -> Path:
    """Write docs/results/NAME.json atomically with the command and the date inside."""
    from cornerlab.runs.atomic import write_text_atomic

    if not name.replace("_", "").replace("-", "").isalnum():
        raise ValueError(f"results name {name!r}: letters, digits, '_' and '-' only")
    document = {
        "name": name,
        "command": command or command_line(),
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(),
        "code": code_version(),
        "results": _finite(results),
    }
    path = Path(folder or RESULTS_DIR) / f"{name}.json"
    write_text_atomic(path, json.dumps(document, indent=2, allow_nan=False) + "\n")
    return path


def read_results(name: str, *, folder: Path | None = None) -> dict:
    """The whole document (with `command` and `date`) of docs/results/NAME.json."""
    path = Path(folder or RESULTS_DIR) / f"{name}.json"
    return json.loads(path.read_text(encoding="utf-8"))
