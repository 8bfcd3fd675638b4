"""Issue 11's detection goals pooled over sweeps of several seeds of one code, with 95 % intervals.

One 300-case sweep measures a rate to a few points: seeds of the same code have scattered by
up to ten points around the goals. Pooled over several seeds, the rate and its interval say
whether the diagnosis meets a goal, not whether one draw of cases did.

Usage: python benchmarks/pool_detection_sweeps.py --seeds 10 11 12 [--name NAME]
Reads docs/results/detection_sweep_seedS.json for each seed (written by detection_sweep.py
--part sweep). Each must record the commit it ran from with its code unmodified
(figures/results_file.code_version), and the code, every file but docs/ and README.md,
must be the same at all those commits (`git diff`): rates of different code do not pool.
Counts are the files' rates times their cases; intervals are Wilson score intervals.
Writes docs/results/NAME.json (default detection_sweep_pooled).
"""

import argparse
import json
import subprocess
import sys


def same_code(commits: list[str]) -> list[str]:
    """The code files that differ between the first commit and any other (empty: the
    same code). What measurements write (docs/, README.md) is not code."""
    from cornerlab.figures.results_file import RESULTS_DIR, WRITTEN_BY_MEASUREMENTS

    root = RESULTS_DIR.parent.parent
    changed = set()
    for other in commits[1:]:
        out = subprocess.run(["git", "-C", str(root), "diff", "--name-only", commits[0], other,
                              "--", ".", *(f":!{p}" for p in WRITTEN_BY_MEASUREMENTS)],
                             capture_output=True, text=True, check=True).stdout
        changed.update(out.split())
    return sorted(changed)


def main(argv=None):
    from cornerlab.figures.results_file import RESULTS_DIR, read_results, write_results

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--name", default="detection_sweep_pooled")
    args = parser.parse_args(argv)
    documents = {}
    for seed in args.seeds:
        name = f"detection_sweep_seed{seed}"
        if not (RESULTS_DIR / f"{name}.json").exists():
            sys.exit(f"{RESULTS_DIR / name}.json: no sweep of seed {seed} (run "
                     f"benchmarks/detection_sweep.py --part sweep --seed {seed} --name {name})")
        doc = read_results(name)
        code = doc.get("code")
        if not code or code.get("modified"):
            sys.exit(f"{name}.json: " + ("records no commit (written before results files "
                                         "recorded one)" if not code else
                                         f"ran from commit {code['commit'][:10]} with its code "
                                         "modified") + ": its code is unknown, it cannot pool")
        if "sweep" not in doc["results"]:
            sys.exit(f"{name}.json: holds no sweep part")
        documents[seed] = doc
    changed = same_code([d["code"]["commit"] for d in documents.values()])
    if changed:
        sys.exit("the seeds ran different code; files that differ: " + ", ".join(changed[:10]))
    from cornerlab.sweeps.pooled_rates import pool

    path = write_results(args.name, pool(documents))
    print(json.dumps({"results": str(path)}))


if __name__ == "__main__":
    main()
