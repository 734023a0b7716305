"""`marjam run SCENARIO --policy NAME`: evaluate an untrained policy (a table, or --json)."""


from ..evaluation import MAX_EPISODES
from ..policies import POLICIES, make_policy
from .common import (
    add_candidates,
    add_episode_output,
    add_scenario_changes,
    bounded,
    changed_scenario,
    evaluate_and_print,
    int_at_least,
    policy_options,
)


def _run(args):
    scenario = changed_scenario(args.scenario, args)
    policy, scenario = make_policy(args.policy, scenario, seed=args.seed, **policy_options(args))
    return evaluate_and_print(scenario, policy, args)


def add_run(subparsers):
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
    add_candidates(p)
    p.add_argument("--episodes", type=bounded(int, ge=1, le=MAX_EPISODES), default=10, metavar="K",
                   help=f"episodes, at most {MAX_EPISODES:,} (default 10)")
    p.add_argument("--seed", type=int_at_least(0), default=1000, metavar="S",
                   help="seed of the first episode (default 1000)")
    add_scenario_changes(p)
    p.add_argument("--json", action="store_true", help="print the results as one JSON object on stdout")
    add_episode_output(p)
    p.set_defaults(func=_run)


