"""`marjam experiment FILE`: run a grid of training runs, resuming where it stopped."""

import os
import sys
from pathlib import Path

from .common import EXIT_OK, InvalidFlags, int_at_least


def _experiment(args):
    from ..experiments import (
        check_output,
        estimate_line,
        is_finished,
        load_experiment,
        read_run_record,
        run_experiment,
    )
    from ..experiments.estimate import CONFIRM_CPU_HOURS, estimated_cpu_seconds

    experiment = load_experiment(args.file)  # checked whole: a bad file is refused before anything runs
    out = args.out or os.path.join("results", experiment.name)
    check_output(out)  # a folder, creatable and writable, before the first run starts
    where = "on a process pool" if args.ray is None else f"on Ray ({args.ray or 'a local Ray'})"
    print(f"experiment {experiment.name}: {len(experiment.plans)} runs {where} into {out}", file=sys.stderr)
    left = [plan for plan in experiment.plans if not is_finished(Path(out) / plan.folder)]
    cpu_s = estimated_cpu_seconds(experiment, left)
    print(estimate_line(experiment, left, args.workers or min(os.cpu_count() or 1, max(len(left), 1)), cpu_s),
          file=sys.stderr)
    if cpu_s / 3600 > CONFIRM_CPU_HOURS and not args.yes:
        raise InvalidFlags(f"{args.file}: the runs left are estimated at {cpu_s / 3600:,.0f} CPU-hours, more than "
                           f"{CONFIRM_CPU_HOURS:,.0f} (a year of one CPU): check the budgets and the grid, and add "
                           "--yes to start it anyway")
    status = run_experiment(experiment, out, workers=args.workers, use_ray=args.ray is not None,
                            ray_address=args.ray or None)
    width = max(len(name) for name in status)
    for plan in experiment.plans:
        metrics = read_run_record(Path(out) / plan.folder, plan)["eval"]["metrics"]
        print(f"{plan.folder.ljust(width)}  {status[plan.folder]:7}  total reward "
              f"{metrics['total_reward']['mean']:9.2f}  total secrecy {metrics['total_secrecy_rate']['mean']:8.2f} "
              f"bit/s/Hz  energy {metrics['total_energy_j']['mean']:10,.0f} J")
    return EXIT_OK


def add_experiment(subparsers):
    p = subparsers.add_parser(
        "experiment", help="run a grid of training runs (scenarios x algorithms x ... x seeds)",
        description="Train every point of an experiment file's grid into its own run folder, several at once on "
                    "a process pool; finished runs are skipped, so a stopped experiment resumes (the file format "
                    "is in docs/experiments.md and marjam/experiments/).")
    p.add_argument("file", metavar="FILE", help="an experiment YAML file")
    p.add_argument("--out", metavar="DIR", help="results folder (default results/NAME)")
    p.add_argument("--workers", type=int_at_least(1), metavar="W",
                   help="runs trained at once (default: one per CPU)")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="run the grid as Ray tasks: on the cluster at ADDRESS ('auto', 'ray://head:10001'), or "
                        "on a local Ray started here when no ADDRESS is given (needs pip install 'marjam[ray]')")
    p.add_argument("--yes", action="store_true",
                   help="start even when the estimate is over a year of CPU (without it, such an experiment is "
                        "refused after the estimate is printed)")
    p.set_defaults(func=_experiment)


