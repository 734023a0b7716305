"""The `marjam` command line (SPEC 12).

    marjam scenarios                      list the shipped scenarios
    marjam check FILE                     validate a scenario file and summarise it
    marjam run SCENARIO --policy NAME     evaluate an untrained policy (table, or --json)
    marjam train SCENARIO --algo ALGO     train sac-cvae, sac, ddpg, td3 or ppo, then compare with random and hover
    marjam eval CHECKPOINT | --policy P   evaluate a checkpoint (or a named policy) by SPEC 12's protocol
    marjam replay FILE_OR_DIR             log stored episodes to rerun, or draw them (--png, --video)
    marjam experiment FILE                run a grid of training runs, resuming where it stopped
    marjam report RESULTS_DIR             tables and figures from an experiment's runs
    marjam tune SCENARIO --algo ALGO      tune a learner's settings with Optuna into a config file (train --config)

Exit status: 0 success; 2 invalid input (a bad scenario, experiment or config
value, a bad or corrupt file, a bad flag: any `marjam.errors.InvalidInput`, a
one-paragraph message on stderr naming the file and key, no traceback); 1 any
other failure (a message on stderr; the traceback too when ``MARJAM_DEBUG=1``).

Each subcommand is one ``_add_<name>(subparsers)`` function that declares its
flags and sets ``func``, a function of the parsed arguments returning the
exit status; add a command by writing one and listing it in `COMMANDS`.
"""

import argparse
import json
import os
import sys
import traceback
import warnings
from pathlib import Path

from .errors import InvalidInput, Notice
from .evaluation import evaluate, format_comparison, format_results
from .files import check_output_dir, check_output_file, path_safe
from .policies import POLICIES, make_policy
from .scenario import budget_note, describe, load_scenario, shipped_scenarios

EXIT_OK, EXIT_FAILURE, EXIT_INVALID = 0, 1, 2


class _InvalidInput(InvalidInput):
    """A bad combination of flags or a missing path: exit status 2, one paragraph."""


def _int_at_least(lowest):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {value}")
        return value

    parse.__name__ = f"integer >= {lowest}"
    return parse


def _discount(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"a discount must lie in (0, 1), got {value:g}")
    return value


def _mib(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of MiB, got {text!r}") from None
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def _weights(text):
    """'W1,W2': the reward weights w_secrecy, w_energy (SPEC 7)."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected W1,W2 (two numbers), got {text!r}") from None


def _add_scenario_changes(p):
    p.add_argument("--weights", type=_weights, metavar="W1,W2",
                   help="reward weights w_secrecy,w_energy, overriding the scenario's (e.g. 0.6,0.4)")
    p.add_argument("--no-jamming", action="store_true",
                   help="the non-jamming baseline: the jammers are absent (they neither fly nor transmit, and "
                        "their energy is not counted); Alice alone is controlled")


def _add_candidates(p):
    p.add_argument("--candidates", type=_int_at_least(1), default=64, metavar="C",
                   help="greedy: candidate joint actions tried on clones of the state each slot (default 64)")


def _policy_options(args):
    return {"candidates": args.candidates} if args.policy == "greedy" else {}


def _add_rerun(p):
    p.add_argument("--rerun", nargs="+", metavar=("SINK", "TARGET"),
                   help="log the episodes to rerun: 'spawn' (a local viewer, live), 'save FILE.rrd', 'serve' "
                        "(gRPC plus the web viewer on this machine; prints the URL; Ctrl-C stops) or "
                        "'connect [URL]' (a running viewer)")


def _add_episode_output(p):
    _add_rerun(p)
    p.add_argument("--save-episodes", metavar="DIR",
                   help="store every episode (positions, estimates, powers, metrics) as DIR/episode_<seed>.npz, "
                        "for `marjam replay`")


def _rerun_sink(args):
    """(sink, target) of --rerun, checked; (None, None) without it.  The target of 'serve' is its
    (gRPC port, web viewer port), either None where not given."""
    if not args.rerun:
        return None, None
    from .viz.rerun import SINKS

    forms = "spawn, save FILE.rrd, serve [GRPC_PORT [WEB_PORT]] or connect [URL]"
    sink, *rest = args.rerun
    if sink not in SINKS or len(rest) > (2 if sink == "serve" else 1):
        raise _InvalidInput(f"--rerun takes {forms}, got {' '.join(args.rerun)}")
    if sink == "save" and not rest:
        raise _InvalidInput("--rerun save needs a FILE.rrd to write")
    if sink == "spawn" and rest:
        raise _InvalidInput(f"--rerun spawn takes no argument, got {rest[0]!r}")
    if sink == "serve":
        if not all(port.isdigit() and 0 < int(port) < 65536 for port in rest):
            raise _InvalidInput(f"--rerun serve takes up to two TCP ports (1-65535), gRPC then web viewer, "
                                f"got {' '.join(rest)}")
        ports = [int(port) for port in rest] + [None] * (2 - len(rest))
        return sink, (tuple(ports) if rest else None)
    return sink, (rest[0] if rest else None)


class _EpisodeOutput:
    """What --rerun and --save-episodes ask of an evaluation or a replay."""

    def __init__(self, args):
        self.sink, self.target = _rerun_sink(args)
        self.directory = getattr(args, "save_episodes", None)
        if self.directory is not None:
            check_output_dir(self.directory, "--save-episodes")
        if self.sink == "save":
            check_output_file(self.target, "--rerun save")
        self.recording = self.logger = None
        if self.sink is not None:
            from .viz.rerun import EpisodeLogger, open_recording

            self.recording, self.sink = open_recording(self.sink, self.target,
                                                       announce=lambda line: print(line, file=sys.stderr))
            self.logger = EpisodeLogger(self.recording)

    def recorder(self):
        """An `EpisodeRecorder` logging live, or None when nothing is asked for."""
        if self.logger is None and self.directory is None:
            return None
        from .episodes import EpisodeRecorder

        return EpisodeRecorder([self.logger.log_row] if self.logger is not None else [])

    def finish(self, episodes):
        """Store `episodes` where --save-episodes asks, end the rerun recording, and say where each went."""
        if self.directory is not None:
            from .episodes import save_episode

            for episode in episodes:
                save_episode(episode, self.directory)
            print(f"marjam: saved {len(episodes)} episode(s) to {self.directory}/episode_<seed>.npz "
                  f"(`marjam replay {self.directory}` replays them)", file=sys.stderr)
        if self.recording is not None:
            from .viz.rerun import wait_while_served

            self.recording.flush()
            seeds = ", ".join(str(episode.seed) for episode in episodes)
            what = (f"{len(episodes)} episodes (seeds {seeds}), a tab each" if len(episodes) > 1 else
                    f"1 episode (seed {seeds})")
            if self.sink == "save":
                print(f"marjam: wrote the rerun recording of {what} to {self.target} (open it with "
                      f"`rerun {self.target}`)", file=sys.stderr)
            elif self.sink == "spawn":
                print(f"marjam: streamed {what} to the rerun viewer spawned here", file=sys.stderr)
            elif self.sink == "connect":
                print(f"marjam: streamed {what} to the rerun viewer at "
                      f"{self.target or 'its default address, 127.0.0.1:9876'}", file=sys.stderr)
            wait_while_served(self.sink)
            self.recording.disconnect()


def _evaluate_with_output(scenario, policy, args):
    output = _EpisodeOutput(args)
    recorder = output.recorder()
    results = evaluate(scenario, policy, episodes=args.episodes, seed=args.seed, progress=True, recorder=recorder)
    if recorder is not None:
        output.finish(recorder.episodes)
    return results


def _changed_scenario(spec, args):
    """The scenario named or loaded, with --weights and --no-jamming applied."""
    return load_scenario(spec).changed(args.weights, jamming=not args.no_jamming)


# --- scenarios -----------------------------------------------------------------


def _summary_line(scenario):
    patterns = ", ".join(e.pattern for e in scenario.eves)
    return (f"J = {len(scenario.bobs)} jammer(s), M = {scenario.n_eves} Eve(s) ({patterns}), "
            f"jamming {'on' if scenario.jamming else 'off'}, "
            f"{scenario.time.slots} slots x {scenario.time.slot_s:g} s"
            + (f"; {budget_note(scenario)}" if scenario.budget_binds else ""))


def _scenarios(args):
    names = shipped_scenarios()
    width = max(map(len, names), default=0)
    for name in names:
        print(f"{name.ljust(width)}  {_summary_line(load_scenario(name))}")
    return EXIT_OK


def _add_scenarios(subparsers):
    p = subparsers.add_parser("scenarios", help="list the shipped scenarios",
                              description="List the scenarios shipped with marjam, one line each.")
    p.set_defaults(func=_scenarios)


# --- check ---------------------------------------------------------------------


def _check(args):
    print(describe(load_scenario(args.file)))
    return EXIT_OK


def _add_check(subparsers):
    p = subparsers.add_parser("check", help="validate a scenario file and summarise it",
                              description="Validate a scenario file (or shipped name) and print its summary.")
    p.add_argument("file", metavar="FILE", help="a scenario YAML file, or the name of a shipped scenario")
    p.set_defaults(func=_check)


# --- run -----------------------------------------------------------------------


def _run(args):
    scenario = _changed_scenario(args.scenario, args)
    policy, scenario = make_policy(args.policy, scenario, seed=args.seed, **_policy_options(args))
    results = _evaluate_with_output(scenario, policy, args)
    if args.json:
        print(json.dumps(results, allow_nan=False))
    else:
        print(format_results(results))
    return EXIT_OK


def _add_run(subparsers):
    p = subparsers.add_parser(
        "run", help="evaluate an untrained policy on a scenario",
        description="Run K episodes of a policy (episode k seeded SEED + k) and report the metrics of "
                    "docs/MODEL.md, 'Evaluation protocol'.")
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario name or a scenario YAML file")
    p.add_argument("--policy", required=True, choices=sorted(POLICIES),
                   help="random: uniform actions; hover: no movement, budget spread evenly; "
                        "nojam: hover with the jammers absent; greedy: the best immediate reward among "
                        "--candidates joint actions each slot; heuristic: Alice flies to the vessel, each "
                        "jammer to its last-seen Eve at 0.2 mW")
    _add_candidates(p)
    p.add_argument("--episodes", type=_int_at_least(1), default=10, metavar="K", help="episodes (default 10)")
    p.add_argument("--seed", type=_int_at_least(0), default=1000, metavar="S",
                   help="seed of the first episode (default 1000)")
    _add_scenario_changes(p)
    p.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    _add_episode_output(p)
    p.set_defaults(func=_run)


# --- train ---------------------------------------------------------------------


_TRAIN_FLAGS = {"algo": "--algo", "envs": "--envs", "seed": "--seed", "actor": "--actor", "device": "--device",
                "threads": "--threads", "eval_every": "--eval-every", "predictor": "--predictor",
                "budget_share": "--budget-share", "buffer_size": "--buffer-size",
                "replay_save_mib": "--replay-save-mib", "final_policy": "--final-policy"}
"""TrainConfig fields `marjam train` sets, by flag; None in the parsed arguments: not given."""


def _starting_settings(args, given):
    """The `Preset` a new run starts from: --preset's, or --config's file (whose one algorithm,
    where it names one, is the run's when --algo is not given: `given` gains it)."""
    from .experiments import load_training_config
    from .runs.settings import Preset, preset

    if args.config is None:
        return preset(args.preset)
    if args.preset is not None:
        raise _InvalidInput("--config and --preset both set the run's settings: name the preset in the config "
                            "file (its `preset:` key), or drop one")
    train, algo_config = load_training_config(args.config)
    if "algo" not in given and len(algo_config) == 1:
        given["algo"] = next(iter(algo_config))
    return Preset(f"the config file {args.config}", train, algo_config)


def _train(args):
    from .learning.defaults import algo_config_for
    from .learning.trainer import TrainConfig, Trainer, evaluate_beside_baselines

    given = {field: getattr(args, field) for field in _TRAIN_FLAGS if getattr(args, field) is not None}
    if args.resume:
        if args.out is None:
            raise _InvalidInput("--resume needs --out DIR, the run folder to continue")
        for flag in ("preset", "config"):
            if getattr(args, flag) is not None:
                raise _InvalidInput(f"--{flag} starts a run; --resume continues one with the settings it was "
                                    f"started with: drop --{flag}")
        device = given.pop("device", None)  # where a run continues is not one of its settings
        expect = {_TRAIN_FLAGS[k]: v for k, v in given.items()}
        if args.gamma is not None:
            expect["--gamma"] = args.gamma
        if args.scenario is not None:
            expect["SCENARIO"] = _changed_scenario(args.scenario, args)
        elif args.weights is not None or args.no_jamming:
            raise _InvalidInput("--weights and --no-jamming change the scenario, which --resume takes from the "
                                "checkpoint: drop them (or give the SCENARIO they apply to, to check it agrees)")
        trainer = Trainer.resume(args.out, steps=args.steps, expect=expect, device=device)
        if trainer.resume_note:
            print(f"marjam: warning: {trainer.resume_note}", file=sys.stderr)
    else:
        if args.scenario is None:
            raise _InvalidInput("train needs a SCENARIO (a shipped name or a YAML file)")
        scenario = _changed_scenario(args.scenario, args)
        chosen = _starting_settings(args, given)
        config = TrainConfig(steps=args.steps or TrainConfig.steps, **{**chosen.train, **given})
        condition = "" if scenario.jamming else "-nojam"
        out = args.out or os.path.join("runs", f"{path_safe(scenario.name)}-{config.algo}{condition}-seed{config.seed}")
        check_output_dir(out, "run folder")
        trainer = Trainer(scenario, config, out=out, algo_config=algo_config_for(config.algo, chosen.algorithm.get(config.algo),
                                                                            gamma=args.gamma))
        resolved = trainer.config
        print(f"training {resolved.algo} on {scenario.name}{'' if scenario.jamming else ' without jamming'} for "
              f"{resolved.steps:,} env steps (LSTM predictor {'on' if resolved.predictor else 'off'}, gamma "
              f"{trainer.algo_config.gamma:g}{', fair-share input on' if resolved.budget_share else ''}); "
              f"run folder {out}", file=sys.stderr)
    result = trainer.train()
    ends = result["policy_env_steps"]
    print(f"checkpoint: {trainer.out / 'checkpoint.pt'} (latest)" + (
        f"; the run ends with best.pt, from env step {ends:,} (its best evaluation on the validation seeds)"
        if ends != trainer.env_steps else ""), file=sys.stderr)
    if args.no_compare:
        print(format_results(result))
    else:
        print(format_comparison(evaluate_beside_baselines(trainer.scenario, result)))
    return EXIT_OK


def _add_train(subparsers):
    from .runs.settings import PRESETS
    from .learning.trainer import ACTOR_LAYOUTS, ALGORITHMS, TrainConfig

    p = subparsers.add_parser(
        "train", help="train a controller (sac-cvae, sac, ddpg, td3, ppo) on a scenario",
        description="Train centrally on many simulated episodes at once; evaluate every --eval-every env steps "
                    "on the validation seeds (2000 on), write metrics.jsonl and checkpoint.pt to the run folder, "
                    "and end with the trained policy beside the random and hover policies on the test seeds "
                    "(1000-1009; docs/MODEL.md, 'Evaluation protocol').")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", default=None,
                   help="a shipped scenario name or a scenario YAML file (not needed with --resume)")
    p.add_argument("--algo", choices=list(ALGORITHMS), default=None,
                   help="sac-cvae: the paper's method; sac: conventional SAC; ddpg; td3; ppo (default sac-cvae; "
                        "hyper-parameters in each algorithm's config, see the README)")
    p.add_argument("--steps", type=_int_at_least(1), default=None, metavar="N",
                   help=f"budget in env steps over all copies (default {TrainConfig.steps:,})")
    p.add_argument("--envs", type=_int_at_least(1), default=None, metavar="B",
                   help="episodes simulated at once (default 32; 8 where the scenario's power budget binds)")
    p.add_argument("--seed", type=_int_at_least(0), default=None, metavar="S", help="seed (default 0)")
    _add_scenario_changes(p)
    p.add_argument("--actor", choices=ACTOR_LAYOUTS, default=None,
                   help="per-agent: each UAV's actor on its own observation (default); joint: one actor on "
                        "the global state (the paper's)")
    p.add_argument("--device", choices=("cpu", "cuda", "auto"), default=None,
                   help="torch device (default cpu); with --resume, where the run continues (a run trained on a "
                        "GPU continues on a CPU machine, and back)")
    p.add_argument("--threads", type=_int_at_least(1), default=None, metavar="T",
                   help=f"torch CPU threads (default {TrainConfig.threads})")
    p.add_argument("--eval-every", type=_int_at_least(1), default=None, metavar="N",
                   help=f"evaluate and checkpoint every N env steps (default {TrainConfig.eval_every:,}; "
                        "the paper: 80)")
    p.add_argument("--predictor", action=argparse.BooleanOptionalAction, default=None,
                   help="replace each Eve's history in the inputs by the LSTM predictor's estimate (paper V-C). "
                        "Default: on for sac-cvae, whose contribution it is; off for the baselines, as the paper "
                        "compares them (--predictor on a baseline is the 'SAC + LSTM' ablation)")
    p.add_argument("--gamma", type=_discount, default=None, metavar="G",
                   help="discount factor, overriding the algorithm's (default: the paper's 0.9, on every "
                        "scenario: a longer one was screened for budgets that bind and lost, see the README)")
    p.add_argument("--budget-share", action=argparse.BooleanOptionalAction, default=None,
                   help="give each UAV its fair share of its power budget (budget left per slot left, over "
                        "P_max) as an input. Default: on where the scenario's budget binds, off elsewhere")
    p.add_argument("--buffer-size", type=_int_at_least(1), default=None, metavar="N",
                   help=f"off-policy: replay capacity in transitions (default {TrainConfig.buffer_size:,}); "
                        "train refuses, before allocating, a buffer the machine's memory cannot hold")
    p.add_argument("--replay-save-mib", type=_mib, default=None, metavar="MIB",
                   help=f"save the replay buffer beside each checkpoint while it takes at most MIB MiB "
                        f"(default {TrainConfig.replay_save_mib:g}; 0: never): only then is --resume exact")
    p.add_argument("--out", metavar="DIR", help="run folder (default runs/SCENARIO-ALGO-seedS, the scenario "
                                                "name made path-safe)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its latest checkpoint, exactly as if it had not stopped "
                        "(--steps may extend it; any other flag must agree with the run's settings)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="start from a named set of settings, under the other flags: paper = "
                        f"{PRESETS['paper'].description} (default: the fast defaults, see the README)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="start from a training config file (YAML: train: TrainConfig fields, algo_config: "
                        "{algorithm: its fields}, optional preset:), under the other flags; `marjam tune` "
                        "writes one. Where it configures one algorithm and --algo is not given, that one")
    p.add_argument("--final-policy", choices=("best", "last"), default=None,
                   help="the policy the run ends with: best = the highest evaluation on the validation seeds "
                        "(best.pt), last = where training stopped (default best; checkpoint.pt is kept either way)")
    p.add_argument("--no-compare", action="store_true", help="skip the closing random and hover evaluations")
    p.set_defaults(func=_train)


# --- eval ----------------------------------------------------------------------


def _eval(args):
    if (args.checkpoint is None) == (args.policy is None):
        raise _InvalidInput("give either a CHECKPOINT (file or run folder) or --policy NAME")
    if args.checkpoint is not None and (Path(args.checkpoint) / "torchrl_policy.pt").is_file():
        from .torchrl import load_torchrl_run  # a run of TorchRL's learners (marjam.torchrl.training's POLICY_FILE)

        policy, trained_on = load_torchrl_run(args.checkpoint)
        scenario = _changed_scenario(args.scenario or trained_on, args)
    elif args.checkpoint is not None:
        from .learning.trained import LearnedPolicy, load_trained

        try:
            trained = load_trained(args.checkpoint)
            scenario = _changed_scenario(args.scenario or trained.scenario, args)
            if not trained.scenario.jamming:  # trained without jammers: evaluated without them
                scenario = scenario.changed(jamming=False)
            inputs = trained.inputs(scenario)
        except (FileNotFoundError, ValueError) as exc:
            raise _InvalidInput(str(exc)) from None
        policy = LearnedPolicy(trained.agent, inputs, trained.normalisers, deterministic=not args.stochastic,
                               name=trained.config.algo)
    else:
        if args.scenario is None:
            raise _InvalidInput("--policy needs --scenario SCENARIO")
        policy, scenario = make_policy(args.policy, _changed_scenario(args.scenario, args),
                                       seed=args.seed, **_policy_options(args))
    results = _evaluate_with_output(scenario, policy, args)
    print(json.dumps(results, allow_nan=False) if args.json else format_results(results))
    return EXIT_OK


def _add_eval(subparsers):
    p = subparsers.add_parser(
        "eval", help="evaluate a trained checkpoint or a named policy (the evaluation protocol of docs/MODEL.md)",
        description="Evaluate K episodes (seeds SEED ... SEED+K-1, the deterministic action of a learned policy) "
                    "and print the metrics of docs/MODEL.md, 'Evaluation protocol', mean and spread over episodes.")
    p.add_argument("checkpoint", metavar="CHECKPOINT", nargs="?", default=None,
                   help="a checkpoint file, or a run folder (its latest checkpoint)")
    p.add_argument("--policy", choices=sorted(POLICIES), help="a policy that needs no training, instead")
    _add_candidates(p)
    p.add_argument("--scenario", metavar="SCENARIO",
                   help="scenario to evaluate on (default: the checkpoint's; required with --policy)")
    p.add_argument("--episodes", type=_int_at_least(1), default=10, metavar="K", help="episodes (default 10)")
    p.add_argument("--seed", type=_int_at_least(0), default=1000, metavar="S",
                   help="seed of the first episode (default 1000)")
    _add_scenario_changes(p)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    _add_episode_output(p)
    p.set_defaults(func=_eval)


# --- replay --------------------------------------------------------------------


def _replay_input(path):
    """Refuse, before numpy would, a file that is not an episode archive: a rerun recording (what
    --rerun save writes, and easily mistaken for one) gets the command that opens it."""
    path = Path(path)
    if not path.is_file() or path.suffix == ".npz":
        return
    reads = "replay reads the .npz episodes that --save-episodes writes (a file or a folder of them)"
    if path.suffix in (".rrd", ".rbl"):
        raise _InvalidInput(f"{reads}; {path} is a rerun recording: open it with `rerun {path}`")
    raise _InvalidInput(f"{reads}; {path} is not one (no .npz suffix)")


def _replay(args):
    from .episodes import load_episodes

    _replay_input(args.path)
    if args.png:
        check_output_file(args.png, "--png")
    if args.video:
        from .viz.video import check_video_file

        check_output_file(args.video, "--video")
        check_video_file(args.video, "--video")  # a suffix it writes, and for .mp4 the video extra
    if args.rerun:
        _rerun_sink(args)  # a bad sink is refused before the episodes are read
        if args.rerun[0] == "save" and len(args.rerun) > 1:
            check_output_file(args.rerun[1], "--rerun save")
    try:
        episodes = load_episodes(args.path)
    except (FileNotFoundError, ValueError) as exc:
        raise _InvalidInput(str(exc)) from None
    if args.seed is not None:
        episodes = [e for e in episodes if e.seed == args.seed]
        if not episodes:
            raise _InvalidInput(f"{args.path}: no episode with seed {args.seed}")
    if not args.rerun and not args.png and not args.video:
        raise _InvalidInput("replay needs --rerun SINK (a viewer or a file), --png FILE and/or --video FILE")
    if args.png:
        from .viz.figure import DPI, FIGURE_SIZE_IN, episode_figure

        episode_figure(episodes[0], args.png)
        width, height = (round(DPI * inches) for inches in FIGURE_SIZE_IN)
        others = f"; the first of {len(episodes)}, --seed S draws another" if len(episodes) > 1 else ""
        print(f"marjam: wrote the figure of episode seed {episodes[0].seed} to {args.png} "
              f"({width} x {height} pixels{others})", file=sys.stderr)
    if args.video:
        from .viz.video import episode_video

        episode_video(episodes[0], args.video, fps=args.fps)
        others = f"; the first of {len(episodes)}, --seed S animates another" if len(episodes) > 1 else ""
        print(f"marjam: wrote the animation of episode seed {episodes[0].seed} to {args.video} "
              f"({episodes[0].slots} frames, one per slot, at {args.fps} a second{others})", file=sys.stderr)
    if args.rerun:
        output = _EpisodeOutput(args)
        for index, episode in enumerate(episodes):
            output.logger.log_episode(episode, index)
        output.finish(episodes)  # replay has no --save-episodes: this only ends the recording and says where
    return EXIT_OK


def _add_replay(subparsers):
    p = subparsers.add_parser(
        "replay", help="log stored episodes to rerun, or draw one as a PNG or an animation",
        description="Log episodes stored by `marjam eval --save-episodes DIR` (or `marjam run`) to rerun without "
                    "recomputing them, each in its own tab (entities under episode_<seed>/), and/or draw the "
                    "first as a static figure (3D trajectories beside the secrecy rate per slot) or animate "
                    "that figure slot by slot.")
    p.add_argument("path", metavar="FILE_OR_DIR",
                   help="an episode_<seed>.npz file, or a folder of them (not an .rrd: open that with `rerun FILE`)")
    p.add_argument("--seed", type=_int_at_least(0), metavar="S", help="only the episode of seed S")
    p.add_argument("--png", metavar="FILE", help="draw the (first) episode to FILE (1200 x 500 pixels)")
    p.add_argument("--video", metavar="FILE",
                   help="animate the (first) episode to FILE.mp4 (needs pip install 'marjam[video]') or FILE.gif: "
                        "the --png figure after each slot, one frame per slot (1200 x 500 pixels)")
    p.add_argument("--fps", type=_int_at_least(1), default=10, metavar="F",  # episode_video.FPS (not imported here)
                   help="--video: frames, that is slots, a second (default 10: a 100-slot episode lasts 10 s)")
    _add_rerun(p)
    p.set_defaults(func=_replay)


# --- experiment ----------------------------------------------------------------


def _tune(args):
    from .learning.config import TrainConfig
    from .tuning import Tuning

    scenario = load_scenario(args.scenario)
    out = Path(args.out or os.path.join("runs", f"tune-{path_safe(scenario.name)}-{args.algo}"))
    check_output_dir(out, "tuning folder")
    tuning = Tuning(scenario, args.algo, trials=args.trials, budget=args.budget, out=out, storage=args.storage,
                    study=args.study, seed=args.seed, eval_every=args.eval_every or min(TrainConfig.eval_every, args.budget))
    print(f"tuning {args.algo} on {scenario.name}: study {tuning.study!r} in {tuning.storage}, {args.trials} trials "
          f"of {args.budget:,} env steps, judged on the validation seeds (2000 on)", file=sys.stderr)
    study = tuning.run()
    best = study.best_trial
    print(f"best: trial {best.number}, validation total reward {best.value:.2f}; its settings in "
          f"{out / 'best.yaml'}\n  marjam train {args.scenario} --config {out / 'best.yaml'} --steps {args.budget}")
    return EXIT_OK


def _add_tune(subparsers):
    from .learning.config import TrainConfig
    from .tuning import SEARCH_SPACES

    p = subparsers.add_parser(
        "tune", help="tune a learner's settings with Optuna; writes the best as a config file",
        description="Search the algorithm's config fields (ranges in the README, 'Tuning') with Optuna: each "
                    "trial trains BUDGET env steps, is judged and pruned on its periodic evaluations on the "
                    "validation seeds (never the test seeds 1000-1009), and the best trial's settings are "
                    "written to best.yaml, which `marjam train --config` and experiment files (config:) take. "
                    "The study lives in a database (SQLite in the tuning folder by default), so a killed "
                    "tuning run resumes and several machines can share one study.")
    p.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario name or a scenario YAML file")
    p.add_argument("--algo", choices=list(SEARCH_SPACES), default="sac-cvae", help="the learner (default sac-cvae)")
    p.add_argument("--trials", type=_int_at_least(1), default=20, metavar="N",
                   help="finished (complete or pruned) trials the study ends with, over every machine and "
                        "restart (default 20)")
    p.add_argument("--budget", type=_int_at_least(1), default=20_000, metavar="STEPS",
                   help="env steps per trial (default 20,000)")
    p.add_argument("--eval-every", type=_int_at_least(1), default=None, metavar="N",
                   help=f"evaluate (and report to the pruner) every N env steps (default {TrainConfig.eval_every:,}, or BUDGET if less)")
    p.add_argument("--seed", type=_int_at_least(0), default=0, metavar="S", help="every trial's seed (default 0)")
    p.add_argument("--storage", metavar="URL", default=None,
                   help="the study database, any SQLAlchemy URL, e.g. postgresql://user:password@host/db "
                        "(default sqlite:///OUT/study.db)")
    p.add_argument("--study", metavar="NAME", default=None, help="the study's name (default SCENARIO-ALGO)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="tuning folder: trial run folders and best.yaml (default runs/tune-SCENARIO-ALGO)")
    p.set_defaults(func=_tune)


def _experiment(args):
    from .experiments import (
        check_output,
        estimate_line,
        is_finished,
        load_experiment,
        read_run_record,
        run_experiment,
    )

    experiment = load_experiment(args.file)  # checked whole: a bad file is refused before anything runs
    out = args.out or os.path.join("results", experiment.name)
    check_output(out)  # a folder, creatable and writable, before the first run starts
    where = "on a process pool" if args.ray is None else f"on Ray ({args.ray or 'a local Ray'})"
    print(f"experiment {experiment.name}: {len(experiment.plans)} runs {where} into {out}", file=sys.stderr)
    left = [plan for plan in experiment.plans if not is_finished(Path(out) / plan.folder)]
    print(estimate_line(experiment, left, args.workers or min(os.cpu_count() or 1, max(len(left), 1))),
          file=sys.stderr)
    status = run_experiment(experiment, out, workers=args.workers, use_ray=args.ray is not None,
                            ray_address=args.ray or None)
    width = max(len(name) for name in status)
    for plan in experiment.plans:
        metrics = read_run_record(Path(out) / plan.folder, plan)["eval"]["metrics"]
        print(f"{plan.folder.ljust(width)}  {status[plan.folder]:7}  total reward "
              f"{metrics['total_reward']['mean']:9.2f}  total secrecy {metrics['total_secrecy_rate']['mean']:8.2f} "
              f"bit/s/Hz  energy {metrics['total_energy_j']['mean']:10,.0f} J")
    return EXIT_OK


def _add_experiment(subparsers):
    p = subparsers.add_parser(
        "experiment", help="run a grid of training runs (scenarios x algorithms x ... x seeds)",
        description="Train every point of an experiment file's grid into its own run folder, several at once on "
                    "a process pool; finished runs are skipped, so a stopped experiment resumes (the file format "
                    "is in marjam/experiments.py and the README).")
    p.add_argument("file", metavar="FILE", help="an experiment YAML file")
    p.add_argument("--out", metavar="DIR", help="results folder (default results/NAME)")
    p.add_argument("--workers", type=_int_at_least(1), metavar="W",
                   help="runs trained at once (default: one per CPU)")
    p.add_argument("--ray", nargs="?", const="", metavar="ADDRESS",
                   help="run the grid as Ray tasks: on the cluster at ADDRESS ('auto', 'ray://head:10001'), or "
                        "on a local Ray started here when no ADDRESS is given (needs pip install 'marjam[ray]')")
    p.set_defaults(func=_experiment)


def _report(args):
    from .analysis.report import build_report, summary_lines

    report = build_report(args.results, upper_bounds=not args.no_upper_bound, workers=args.workers,
                          page=args.page, bound_iterations=args.upper_bound_iterations, notes=args.notes)
    print("\n".join(summary_lines(report)))
    for copy, kept in report.copies.items():
        print(f"  ({copy}: a copy of {kept}, the same recorded run: counted once)", file=sys.stderr)
    for name, why in report.skipped.items():
        print(f"  (no {name} figure: {why})", file=sys.stderr)
    return EXIT_OK


def _add_report(subparsers):
    p = subparsers.add_parser(
        "report", help="aggregate an experiment's runs into tables (CSV, Markdown) and figures (PNG)",
        description="Read every finished run under RESULTS_DIR and write RESULTS_DIR/report/: the summary table "
                    "(mean and 95%% confidence interval over seeds per scenario, method, weights and budget), "
                    "the paper's claims checked, Pareto fronts and hypervolumes, the gap to the offline upper "
                    "bound, one PNG per figure (the paper's Figs. 3-11, the ablation, the predictor's error, "
                    "layouts) and RESULTS.md, all of it on one page with a caption per figure.  Prints a short "
                    "summary: the runs read, each scenario's best method and floors, the claims counted, and "
                    "the files written.")
    p.add_argument("results", metavar="RESULTS_DIR", nargs="+",
                   help="a folder `marjam experiment` wrote; several are read as one (a run two hold is "
                        "counted once), the report written into the first")
    p.add_argument("--no-upper-bound", action="store_true",
                   help="skip computing the offline upper bounds the runs lack (those already computed are kept)")
    p.add_argument("--workers", type=_int_at_least(1), metavar="W",
                   help="upper bounds computed at once (default: one per CPU)")
    p.add_argument("--upper-bound-iterations", type=_int_at_least(1), metavar="N",
                   help="optimiser iterations per upper bound (default 5000: about 10-20 s a run)")
    p.add_argument("--page", metavar="FILE.md",
                   help="also write the results page there, its figures copied into a folder beside it "
                        "(docs/RESULTS.md: docs/results/)")
    p.add_argument("--notes", metavar="FILE.md", help="a Markdown file of your own reading of the results, "
                                                       "appended to the results page")
    p.set_defaults(func=_report)


COMMANDS = [_add_scenarios, _add_check, _add_run, _add_train, _add_eval, _add_replay, _add_experiment, _add_report,
            _add_tune]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="marjam", description="Secure maritime communication with UAV jammers: simulator and tools.")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(subparsers)
    return parser


def _one_paragraph(message):
    return " ".join(str(message).split())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """marjam's own warnings (`marjam.errors.Notice`: a file read without a checksum, a missing
    optional extra) as one line, not a source location."""
    if issubclass(category, Notice):
        print(f"marjam: warning: {_one_paragraph(message)}", file=sys.stderr)
    else:
        _default_show_warning(message, category, filename, lineno, file, line)


_default_show_warning = warnings.showwarning


def main(argv=None):
    """Parse `argv` (default: `sys.argv[1:]`), run the command, return the exit status."""
    warnings.showwarning = _show_warning
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # argparse: --help (0) or a bad flag (2), its message already printed
        return exit_.code if isinstance(exit_.code, int) else EXIT_OK
    try:
        return args.func(args)
    except InvalidInput as exc:  # a bad scenario, config, file or flag (marjam.errors)
        print(f"marjam: {_one_paragraph(exc)}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:  # stdout closed early (`marjam scenarios | head -1`): stop quietly
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        except (OSError, ValueError):
            pass
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("marjam: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the command line's last line of defence
        if os.environ.get("MARJAM_DEBUG") == "1":
            traceback.print_exc()
        print(f"marjam: error: {type(exc).__name__}: {_one_paragraph(exc)}", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
