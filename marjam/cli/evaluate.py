"""`marjam eval CHECKPOINT | --policy P`: evaluate a trained run (or a named policy) by the evaluation protocol."""

from pathlib import Path

from ..evaluation import MAX_EPISODES
from ..policies import POLICIES, make_policy
from ..runs.folder import TORCHRL_POLICY_NAME
from .common import (
    InvalidFlags,
    add_candidates,
    add_episode_output,
    add_scenario_changes,
    bounded,
    changed_scenario,
    evaluate_and_print,
    int_at_least,
    policy_options,
)


def _eval(args):
    if (args.checkpoint is None) == (args.policy is None):
        raise InvalidFlags("give either a CHECKPOINT (file or run folder) or --policy NAME")
    if args.decoder_only and (args.checkpoint is None or (Path(args.checkpoint) / TORCHRL_POLICY_NAME).is_file()):
        raise InvalidFlags("--decoder-only evaluates a SAC-CVAE run's decoder with its actor switched off: give "
                           "the run's CHECKPOINT (file or folder)")
    if args.checkpoint is not None and (Path(args.checkpoint) / TORCHRL_POLICY_NAME).is_file():
        from ..torchrl import load_torchrl_run  # a run of TorchRL's learners

        policy, trained_on = load_torchrl_run(args.checkpoint)
        scenario = changed_scenario(args.scenario or trained_on, args)
    elif args.checkpoint is not None:
        from ..learning.trained import LearnedPolicy, load_trained

        try:
            trained = load_trained(args.checkpoint)
            scenario = changed_scenario(args.scenario or trained.scenario, args)
            if not trained.scenario.jamming:  # trained without jammers: evaluated without them
                scenario = scenario.changed(jamming=False)
            inputs = trained.inputs(scenario)
        except (FileNotFoundError, ValueError) as exc:
            raise InvalidFlags(str(exc)) from None
        if args.decoder_only and trained.config.algo != "sac-cvae":
            raise InvalidFlags(f"--decoder-only evaluates a SAC-CVAE run's decoder with its actor switched off; "
                               f"{args.checkpoint} is a {trained.config.algo} run, which has no decoder")
        policy = LearnedPolicy(trained.agent, inputs, trained.normalisers, deterministic=not args.stochastic,
                               name=trained.config.algo + (" (decoder only)" if args.decoder_only else ""),
                               decoder_only=args.decoder_only)
    else:
        if args.scenario is None:
            raise InvalidFlags("--policy needs --scenario SCENARIO")
        policy, scenario = make_policy(args.policy, changed_scenario(args.scenario, args),
                                       seed=args.seed, **policy_options(args))
    return evaluate_and_print(scenario, policy, args)


def add_eval(subparsers):
    p = subparsers.add_parser(
        "eval", help="evaluate a trained checkpoint or a named policy (the evaluation protocol of docs/MODEL.md)",
        description="Evaluate K episodes (seeds SEED ... SEED+K-1, the deterministic action of a learned policy) "
                    "and print the metrics of docs/MODEL.md, 'Evaluation protocol', mean and spread over episodes.")
    p.add_argument("checkpoint", metavar="CHECKPOINT", nargs="?", default=None,
                   help="a checkpoint file, or a run folder (its latest checkpoint)")
    p.add_argument("--policy", choices=sorted(POLICIES), help="a policy that needs no training, instead")
    add_candidates(p)
    p.add_argument("--scenario", metavar="SCENARIO",
                   help="scenario to evaluate on (default: the checkpoint's; required with --policy)")
    p.add_argument("--episodes", type=bounded(int, ge=1, le=MAX_EPISODES), default=10, metavar="K",
                   help=f"episodes, at most {MAX_EPISODES:,} (default 10)")
    p.add_argument("--seed", type=int_at_least(0), default=1000, metavar="S",
                   help="seed of the first episode (default 1000)")
    add_scenario_changes(p)
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the policy's mean")
    p.add_argument("--decoder-only", action="store_true",
                   help="SAC-CVAE: evaluate the CVAE's decoder alone, at z = 0 under the optimal condition "
                        "(the actor switched off), on the same episodes: beside the plain evaluation, what the "
                        "actor adds")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    add_episode_output(p)
    p.set_defaults(func=_eval)


