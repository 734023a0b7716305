"""How the total reward depends on the jammers' power: the heuristic (docs/MODEL.md, "Evaluation
protocol") with its jammers at each of a list of fixed powers, the rest of its play unchanged.
A jammer close above its Eve drowns the Eve at a small fraction of P_max, and at power 0 not at
all, so the reward falls off a cliff between p = -1 (0 mW) and the first few hundredths of the
action range above it.  That cliff is what a perturbation of the action must not step over.

    python benchmarks/jammer_power.py [SCENARIO] [--powers MW,MW,...] [--episodes 10] [--seed 2000]

The default seeds are the validation seeds 2000-2009, never the test seeds.
"""

import argparse

from marjam.evaluation import evaluate
from marjam.physics.uav import power_action
from marjam.policies import HeuristicPolicy
from marjam.scenario import load_scenario

POWERS_MW = (0.0, 0.0004, 0.002, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 1.0, 2.0, 4.0)
"""The default powers swept (mW): 0, then from 1e-4 of approach's P_max (4 mW) up to it."""


def sweep(scenario, powers_mw=POWERS_MW, episodes=10, seed=2000):
    """[(jammer power mW, its action p, the evaluation's metrics)] for each power, on the same episodes."""
    scenario = load_scenario(scenario)
    rows = []
    for power in powers_mw:
        policy = HeuristicPolicy(scenario, jammer_power_mw=power)
        metrics = evaluate(scenario, policy, episodes=episodes, seed=seed, progress=False)["metrics"]
        rows.append((power, float(power_action(scenario.constraints, power)), metrics))
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="approach", help="a shipped scenario or a YAML file (default approach)")
    parser.add_argument("--powers", default=",".join(str(p) for p in POWERS_MW), help="jammer powers in mW, comma-separated")
    parser.add_argument("--episodes", type=int, default=10, help="episodes (default 10)")
    parser.add_argument("--seed", type=int, default=2000, help="first episode seed (default 2000, the validation seeds)")
    args = parser.parse_args(argv)
    try:
        powers = [float(p) for p in args.powers.split(",")]
    except ValueError:
        parser.error(f"--powers takes numbers in mW separated by commas, got {args.powers!r}")
    if args.episodes < 1 or any(p < 0 for p in powers):
        parser.error("--episodes must be at least 1 and every power at least 0 mW")
    print(f"the heuristic with its jammers at a fixed power, {args.episodes} episodes from seed {args.seed}\n")
    print("| jammer power | action p | total reward | total secrecy rate | interference violations |")
    print("|---:|---:|---:|---:|---:|")
    for power, p, metrics in sweep(args.scenario, powers, args.episodes, args.seed):
        reward, secrecy = metrics["total_reward"], metrics["total_secrecy_rate"]
        print(f"| {power:g} mW | {p:+.4f} | {reward['mean']:.1f} ± {reward['std']:.1f} | "
              f"{secrecy['mean']:.1f} bit/s/Hz | {metrics['interference_violations']['mean']:.1f} slots |")


if __name__ == "__main__":
    main()
