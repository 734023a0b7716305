"""Keep an experiment's compact records in the repository, and lay them out again to resume from.

    python experiments/records.py keep results/results     # -> experiments/records/results/
    python experiments/records.py restore results           # -> results/results/ (then resume or report)
    python experiments/records.py migrate results/results experiments/results.yaml   # old folder names

A run folder's checkpoint is megabytes; what a later session needs is much less.  `keep` copies,
for every finished run (a folder with ``run.json``), the files `marjam experiment` and `marjam
report` read: ``run.json`` (the grid point, its identity and final evaluation: the experiment
skips the run), ``config.json``, ``eval.json``, ``metrics.jsonl`` (the curves),
``upper_bound.json`` when computed, and the first stored evaluation episode (the trajectories
figure).  `restore` copies them back into ``results/NAME/`` (under the working directory),
where `marjam experiment` then trains only the runs still missing and `marjam report` draws
from all of them.  The predictor-error figure, which reads every stored episode, is the one
thing a restored folder draws from fewer episodes.

Run folders are named ``<readable name>-<identity>`` (`marjam.experiments`).  `migrate` renames
the folders of runs written before that (``approach-sac-cvae-n10000-seed0``) to their names
under the experiment file that produced them: each folder's recorded grid point (``run.json``'s
``run``) is matched to a run of the file, its ``run.json`` rewritten with the identity and
configuration of that run, and its ``run.json``, ``eval.json`` and ``upper_bound.json`` with
checksums (`marjam.files`).  Run it only with the file, at the configuration, that wrote the
runs: the identity says that configuration, it cannot check it.  A folder already migrated is
left as it is; one whose point the file does not hold is named and left alone.
"""

import argparse
import json
import shutil
import sys
import warnings
from dataclasses import asdict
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


def _key(point):
    return json.dumps(point, sort_keys=True)


def migrate(folder, experiment_file, again=False):
    """Rename the run folders under `folder` to the names `experiment_file` gives their runs (see
    the module); returns (renamed, already, unmatched) folder counts.  With `again`, a folder
    already migrated under another identity is migrated again: after a change to marjam that
    changes every identity (a field added to the scenario or an algorithm's config) but not
    what the runs did."""
    from marjam.experiments import RUN_MARKER, Run, load_experiment, run_record
    from marjam.files import UncheckedFile, read_json, write_json

    folder = Path(folder)
    experiment = load_experiment(experiment_file)
    plans = {_key(asdict(plan.run)): plan for plan in experiment.plans}
    renamed, already, unmatched = 0, 0, []
    for marker in sorted(folder.glob(f"*/{RUN_MARKER}")):
        old = marker.parent
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UncheckedFile)  # the old records: written before checksums
            record = read_json(marker, "run record", required=("run", "eval"))
            point = record["run"]
            run = Run(**{**point, "weights": None if point["weights"] is None else tuple(point["weights"])})
            plan = plans.get(_key(asdict(run)))
            if plan is None:
                unmatched.append(old.name)
                continue
            if record.get("identity") not in (None, plan.identity) and not again:
                sys.exit(f"{marker}: identity {record['identity']} is not that of the run {plan.folder} of "
                         f"{experiment_file}: migrated under another configuration; left alone (--again "
                         "migrates it anyway, if only marjam's config schema changed)")
            new = folder / plan.folder
            if record.get("identity") == plan.identity and old == new:
                already += 1
                continue
            if new.exists() and new != old:
                sys.exit(f"{new}: exists already, and {old} records the same run: keep one of them")
            evaluation = old / "eval.json"
            if evaluation.is_file():
                if _key(read_json(evaluation, "evaluation")) != _key(record["eval"]):
                    sys.exit(f"{evaluation}: disagrees with {marker}'s eval: left alone")
                write_json(evaluation, record["eval"])
            bound = old / "upper_bound.json"
            if bound.is_file():
                write_json(bound, read_json(bound, "upper bound"))
        write_json(marker, run_record(plan, experiment.train, record.get("train_s", 0.0), record["eval"]))
        old.rename(new)  # last: a migration cut short is finished by running it again
        renamed += 1
    print(f"{folder}: renamed {renamed} run folders to their names under {experiment_file}, "
          f"{already} already named so" + (f"; {len(unmatched)} not runs of it, left alone: "
                                           f"{', '.join(unmatched)}" if unmatched else ""))
    return renamed, already, len(unmatched)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("keep", help="copy a results folder's compact records").add_argument("results")
    sub.add_parser("restore", help="lay records out under results/NAME").add_argument("name")
    p = sub.add_parser("migrate", help="rename run folders written before identities to their names")
    p.add_argument("folder", help="a records or results folder of run folders")
    p.add_argument("experiment", help="the experiment file that wrote them")
    p.add_argument("--again", action="store_true",
                   help="also re-identify folders migrated before (after a config schema change, not a new config)")
    args = parser.parse_args(argv)
    if args.command == "keep":
        keep(args.results)
    elif args.command == "restore":
        restore(args.name)
    else:
        migrate(args.folder, args.experiment, args.again)


if __name__ == "__main__":
    main()
