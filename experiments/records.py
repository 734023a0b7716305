"""Keep an experiment's compact records in the repository, and lay them out again to resume from.

    python experiments/records.py keep results/results     # -> experiments/records/results/
    python experiments/records.py restore results           # -> results/results/ (then resume or report)

A run folder's checkpoint is megabytes; what a later session needs is much less.  `keep` copies,
for every finished run (a folder with ``run.json``), the files `marjam experiment` and `marjam
report` read: ``run.json`` (the grid point and final evaluation: the experiment skips the run),
``config.json``, ``eval.json``, ``metrics.jsonl`` (the curves), ``upper_bound.json`` when
computed, and the first stored evaluation episode (the trajectories figure).  `restore` copies
them back into ``results/NAME/``, where `marjam experiment` then trains only the runs still
missing and `marjam report` draws from all of them.  The predictor-error figure, which reads
every stored episode, is the one thing a restored folder draws from fewer episodes.
"""

import argparse
import shutil
import sys
from pathlib import Path

RECORDS = Path(__file__).resolve().parent / "records"
KEPT = ("run.json", "config.json", "eval.json", "metrics.jsonl", "upper_bound.json")


def keep(results):
    results = Path(results)
    target = RECORDS / results.name
    count = 0
    for marker in sorted(results.glob("*/run.json")):
        run = marker.parent
        out = target / run.name
        out.mkdir(parents=True, exist_ok=True)
        for name in KEPT:
            if (run / name).is_file():
                shutil.copy2(run / name, out / name)
        episodes = sorted((run / "episodes").glob("episode_*.npz"))
        if episodes:
            (out / "episodes").mkdir(exist_ok=True)
            shutil.copy2(episodes[0], out / "episodes" / episodes[0].name)
        count += 1
    print(f"kept the records of {count} finished runs of {results} in {target}")


def restore(name):
    source, target = RECORDS / name, Path("results") / name
    if not source.is_dir():
        sys.exit(f"no records named {name!r} in {RECORDS}")
    shutil.copytree(source, target, dirs_exist_ok=True)
    print(f"restored {sum(1 for _ in source.glob('*/run.json'))} finished runs into {target}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("keep", help="copy a results folder's compact records").add_argument("results")
    sub.add_parser("restore", help="lay records out under results/NAME").add_argument("name")
    args = parser.parse_args(argv)
    keep(args.results) if args.command == "keep" else restore(args.name)


if __name__ == "__main__":
    main()
