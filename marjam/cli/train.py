"""`marjam train SCENARIO`: train a learner, then compare it with random and hover (--compare-with).  Its flags for the
training settings are generated from `marjam.runs.settings`: each field's flag, type, bounds and help."""

import argparse
import os
import sys

from ..evaluation import format_comparison, format_results
from ..files import check_output_dir, path_safe
from .common import (
    EXIT_OK,
    InvalidFlags,
    add_scenario_changes,
    bounded,
    changed_scenario,
    discount,
)


def add_setting_flags(p):
    """One flag per training setting (`marjam.runs.settings.TrainConfig`), its type, bounds,
    choices and help taken from the field; every default None, so that a flag not given is told
    apart from one given at the default."""
    import types
    import typing

    from ..runs.settings import TrainConfig, field_help, flag, train_fields

    hints, helps = typing.get_type_hints(TrainConfig), field_help()
    for f in train_fields():
        kind, default = hints[f.name], f.default
        if isinstance(kind, types.UnionType):  # X | None: None is "not given"
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        number = isinstance(default, (int, float)) and not isinstance(default, bool) and not f.name.endswith("seed")
        shown = "" if default is None or "default" in helps[f.name].lower() else (
            f" (default {default:,})" if number else f" (default {default})")
        options = {"default": None, "help": helps[f.name] + shown, "dest": f.name}
        if kind is bool:
            options["action"] = argparse.BooleanOptionalAction
        elif typing.get_origin(kind) is typing.Literal or f.metadata["choices"]:
            options["choices"] = f.metadata["choices"] or typing.get_args(kind)
        else:
            bounds = {name: f.metadata[name] for name in ("ge", "gt", "le", "lt") if name in f.metadata}
            options.update(type=bounded(kind, **bounds), metavar=f.metadata["metavar"] or "N")
        p.add_argument(flag(f), **options)


def _starting_settings(args, given):
    """The `Preset` a new run starts from: --preset's, or --config's file (whose one algorithm,
    where it names one, is the run's when --algo is not given: `given` gains it)."""
    from ..experiments import load_training_config
    from ..runs.settings import Preset, preset

    if args.config is None:
        return preset(args.preset)
    if args.preset is not None:
        raise InvalidFlags("--config and --preset both set the run's settings: name the preset in the config "
                            "file (its `preset:` key), or drop one")
    train, algo_config = load_training_config(args.config)
    if "algo" not in given and len(algo_config) == 1:
        given["algo"] = next(iter(algo_config))
    return Preset(f"the config file {args.config}", train, algo_config)


RUN_FILES = ("config.json", "checkpoint.pt", "metrics.jsonl", "eval.json", "best.pt", "torchrl_policy.pt",
             "run.json")
"""What makes a folder hold a run (`marjam.runs.folder`'s names): a folder with one is refused
as a new run's --out without --resume or --overwrite."""


def holds_run(folder):
    """Whether `folder` holds (part of) a run: one of `RUN_FILES`."""
    from pathlib import Path

    return any((Path(folder) / name).is_file() for name in RUN_FILES)


def _fresh_default(out, stack):
    """The default run folder `out`, or where it holds a run (or another process writes it) the
    first of OUT-2, OUT-3, ... that holds none, locked on `stack` (a `contextlib.ExitStack`)."""
    from ..errors import InvalidInput
    from ..runs.lock import folder_lock

    candidate, n = out, 1
    while True:
        if not os.path.exists(candidate):
            return candidate  # made and locked by the trainer when it starts (not before a refusal)
        if not holds_run(candidate):
            try:
                stack.enter_context(folder_lock(candidate, "the run folder"))
            except InvalidInput:
                pass  # another `marjam train` has just taken it
            else:
                if not holds_run(candidate):
                    return candidate
                stack.close()
        n += 1
        candidate = f"{out}-{n}"


def _train(args):
    from ..runs.lock import folder_lock

    if args.resume and args.overwrite:
        raise InvalidFlags("--resume continues the run in --out, --overwrite clears it for a new one: drop one")
    if args.overwrite and args.out is None:
        raise InvalidFlags("--overwrite clears the run folder --out DIR: give it (the default folder is never "
                           "cleared; a new run there gets a fresh name)")
    from contextlib import ExitStack

    with ExitStack() as stack:  # the run folder's lock, held through the training (the trainer's is this one)
        if args.out is not None and os.path.isdir(args.out):  # a new folder: made and locked when training starts
            stack.enter_context(folder_lock(args.out, "the run folder"))
        return _train_locked(args, stack)


def _train_locked(args, stack):
    from ..learning.algorithms import algo_config_for
    from ..learning.trainer import Trainer, evaluate_beside_baselines
    from ..runs.settings import TrainConfig, train_fields

    given = {f.name: getattr(args, f.name) for f in train_fields()
             if f.name != "steps" and getattr(args, f.name) is not None}
    if args.resume:
        if args.out is None:
            raise InvalidFlags("--resume needs --out DIR, the run folder to continue")
        for option in ("preset", "config"):
            if getattr(args, option) is not None:
                raise InvalidFlags(f"--{option} starts a run; --resume continues one with the settings it was "
                                   f"started with: drop --{option}")
        device = given.pop("device", None)  # where a run continues is not one of its settings
        expect = dict(given)
        if args.gamma is not None:
            expect["gamma"] = args.gamma
        if args.scenario is not None:
            expect["scenario"] = changed_scenario(args.scenario, args)
        elif args.weights is not None or args.no_jamming:
            raise InvalidFlags("--weights and --no-jamming change the scenario, which --resume takes from the "
                                "checkpoint: drop them (or give the SCENARIO they apply to, to check it agrees)")
        trainer = Trainer.resume(args.out, steps=args.steps, expect=expect, device=device)
        if trainer.resume_note:
            print(f"marjam: warning: {trainer.resume_note}", file=sys.stderr)
    else:
        if args.scenario is None:
            raise InvalidFlags("train needs a SCENARIO (a shipped name or a YAML file)")
        scenario = changed_scenario(args.scenario, args)
        chosen = _starting_settings(args, given)
        config = TrainConfig(steps=args.steps or TrainConfig.steps, **{**chosen.train, **given})
        condition = "" if scenario.jamming else "-nojam"
        default = os.path.join("runs", f"{path_safe(scenario.name)}-{config.algo}{condition}-seed{config.seed}")
        out, taken = args.out, ""
        if out is None:
            check_output_dir(default, "run folder")
            out = _fresh_default(default, stack)
            if out != default:
                taken = f" ({default} holds an earlier run)"
        elif holds_run(out):
            if not args.overwrite:
                raise InvalidFlags(f"{out}: the run folder holds a run already: --resume continues it, --overwrite "
                                   "clears it for this new one, or give another --out")
            from ..runs.lock import clear_folder

            clear_folder(out)
        check_output_dir(out, "run folder")
        trainer = Trainer(scenario, config, out=out, algo_config=algo_config_for(config.algo, chosen.algorithm.get(config.algo),
                                                                            gamma=args.gamma, scenario=scenario))
        resolved = trainer.config
        print(f"training {resolved.algo} on {scenario.name}{'' if scenario.jamming else ' without jamming'} for "
              f"{resolved.steps:,} env steps (LSTM predictor {'on' if resolved.predictor else 'off'}, gamma "
              f"{trainer.algo_config.gamma:g}{', fair-share input on' if resolved.budget_share else ''}"
              + (f", replay buffer {resolved.buffer_size:,} transitions, {trainer.buffer_bytes() / 2 ** 30:.2f} GiB"
                 if trainer.buffer_bytes() else "") + f"); run folder {out}{taken}", file=sys.stderr)
    result = trainer.train()
    ends = result["policy_env_steps"]
    print(f"checkpoint: {trainer.out / 'checkpoint.pt'} (latest)" + (
        f"; the run ends with best.pt, from env step {ends:,} (its best evaluation on the validation seeds)"
        if ends != trainer.env_steps else ""), file=sys.stderr)
    if args.no_compare:
        print(format_results(result))
    else:
        print(format_comparison(evaluate_beside_baselines(trainer.scenario, result, args.compare_with)))
    return EXIT_OK


COMPARABLE = ("random", "hover", "heuristic", "greedy")
"""The policies needing no training that a run can be compared with (non-jamming has no jammers)."""


def policy_names(text):
    """--compare-with: comma-separated names of `COMPARABLE`, each once, in the order given."""
    names = [name.strip() for name in text.split(",")]
    unknown = [name for name in names if name not in COMPARABLE]
    if unknown or not names or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected distinct names from {','.join(COMPARABLE)} separated by "
                                         f"commas, got {text!r}")
    return tuple(names)


def add_train(subparsers):
    from ..runs.settings import PRESETS

    p = subparsers.add_parser(
        "train", help="train a controller (sac-cvae, sac, ddpg, td3, ppo) on a scenario",
        description="Train centrally on many simulated episodes at once; evaluate every --eval-every env steps "
                    "on the validation seeds (2000 on), write metrics.jsonl and checkpoint.pt to the run folder, "
                    "and end with the trained policy beside the random and hover policies on the test seeds "
                    "(1000-1009; docs/MODEL.md, 'Evaluation protocol').")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", default=None,
                   help="a shipped scenario name or a scenario YAML file (not needed with --resume)")
    add_setting_flags(p)
    add_scenario_changes(p)
    p.add_argument("--gamma", type=discount, default=None, metavar="G",
                   help="discount factor, overriding the algorithm's (default: the paper's 0.9; for sac-cvae 0.97 "
                        "where the scenario's budget binds, where 0.9 spent it early: docs/training.md, "
                        "'Pacing a budget that binds')")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/SCENARIO-ALGO-seedS, the scenario "
                                                "name made path-safe)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its latest checkpoint, exactly as if it had not stopped "
                        "(--steps may extend it; any other flag must agree with the run's settings)")
    p.add_argument("--overwrite", action="store_true",
                   help="clear --out first where it holds a run, for a new one (without it, a folder holding a run "
                        "is refused: --resume continues it)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="start from a named set of settings, under the other flags: paper = "
                        f"{PRESETS['paper'].description} (default: the fast defaults, docs/training.md)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="start from a training config file (YAML: train: TrainConfig fields, algo_config: "
                        "{algorithm: its fields}, optional preset:), under the other flags; `marjam tune` "
                        "writes one. Where it configures one algorithm and --algo is not given, that one")
    p.add_argument("--compare-with", type=policy_names, default=("random", "hover"), metavar="P,Q",
                   help="the policies the trained one is evaluated beside at the end, on the same test episodes "
                        f"(default random,hover; any of {','.join(COMPARABLE)}: heuristic,greedy are the "
                        "stronger floors, greedy about 1 s an episode)")
    p.add_argument("--no-compare", action="store_true", help="skip the closing evaluations of --compare-with")
    p.set_defaults(func=_train)
