"""`marjam tune SCENARIO --algo ALGO`: tune a learner's settings with Optuna into a training config file."""

import os
import sys
from pathlib import Path

from ..files import check_output_dir, path_safe
from ..scenario import load_scenario
from .common import EXIT_OK, int_at_least


def _tune(args):
    from ..runs.settings import TrainConfig
    from ..tuning import Tuning, masked

    scenario = load_scenario(args.scenario)
    out = Path(args.out or os.path.join("runs", f"tune-{path_safe(scenario.name)}-{args.algo}"))
    check_output_dir(out, "tuning folder")
    tuning = Tuning(scenario, args.algo, trials=args.trials, budget=args.budget, out=out, storage=args.storage,
                    study=args.study, seed=args.seed, eval_every=args.eval_every or min(TrainConfig.eval_every, args.budget))
    print(f"tuning {args.algo} on {scenario.name}: study {tuning.study!r} in {masked(tuning.storage)}, {args.trials} trials "
          f"of {args.budget:,} env steps, judged on the validation seeds (2000 on)", file=sys.stderr)
    study = tuning.run()
    best = study.best_trial
    print(f"best: trial {best.number}, validation total reward {best.value:.2f}; its settings in "
          f"{out / 'best.yaml'}\n  marjam train {args.scenario} --config {out / 'best.yaml'} --steps {args.budget}")
    return EXIT_OK


def add_tune(subparsers):
    from ..runs.settings import TrainConfig
    from ..tuning import SEARCH_SPACES

    p = subparsers.add_parser(
        "tune", help="tune a learner's settings with Optuna; writes the best as a config file",
        description="Search the algorithm's config fields (ranges in docs/tuning.md) with Optuna: each "
                    "trial trains BUDGET env steps, is judged and pruned on its periodic evaluations on the "
                    "validation seeds (never the test seeds 1000-1009), and the best trial's settings are "
                    "written to best.yaml, which `marjam train --config` and experiment files (config:) take. "
                    "The study lives in a database (SQLite in the tuning folder by default), so a killed "
                    "tuning run resumes and several machines can share one study.")
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario name or a scenario YAML file")
    p.add_argument("--algo", choices=list(SEARCH_SPACES), default="sac-cvae", help="the learner (default sac-cvae)")
    p.add_argument("--trials", type=int_at_least(1), default=20, metavar="N",
                   help="finished (complete or pruned) trials the study ends with, over every machine and "
                        "restart (default 20)")
    p.add_argument("--budget", type=int_at_least(1), default=20_000, metavar="STEPS",
                   help="env steps per trial (default 20,000)")
    p.add_argument("--eval-every", type=int_at_least(1), default=None, metavar="N",
                   help=f"evaluate (and report to the pruner) every N env steps (default {TrainConfig.eval_every:,}, or BUDGET if less)")
    p.add_argument("--seed", type=int_at_least(0), default=0, metavar="S", help="every trial's seed (default 0)")
    p.add_argument("--storage", metavar="URL", default=None,
                   help="the study database, any SQLAlchemy URL, e.g. postgresql://user:password@host/db "
                        "(default sqlite:///OUT/study.db)")
    p.add_argument("--study", metavar="NAME", default=None, help="the study's name (default SCENARIO-ALGO)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="tuning folder: trial run folders and best.yaml (default runs/tune-SCENARIO-ALGO)")
    p.set_defaults(func=_tune)


