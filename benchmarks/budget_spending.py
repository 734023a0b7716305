"""Where in the episode a policy spends its power budget: each UAV's mean transmit power per part
of the episode, its budget left half-way, and the MU-rate violation slots per part, over the
evaluation protocol's deterministic episodes (docs/MODEL.md, "Evaluation protocol").  For the
scenarios whose budget binds (docs/training.md, "Pacing a budget that binds"): a policy that spends
early is silent, and pays the rate penalty, late.

    python benchmarks/budget_spending.py [RUN ...] [--policy hover,greedy] [--scenario budget]
        [--seed 3000] [--episodes 10] [--parts 10] [--plot spending.png]

RUN is a trained run folder (its final policy, as `marjam eval RUN` takes it); `--policy` names
planners, evaluated on `--scenario`.  The default seeds are the screening seeds 3000-3009, never the
test seeds.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

from marjam.episodes import EpisodeRecorder
from marjam.evaluation import evaluate
from marjam.policies import make_policy
from marjam.scenario import load_scenario


def spending(scenario, policy, episodes, seed, parts):
    """{'power_mw': [parts, U] mean power per part, 'left_mw': [U] budget left after half the
    slots, 'violations': [parts] MU-rate violation slots per part, 'cumulative_mw': [N, U] mean
    power spent by the end of each slot, 'agents': names}, means over the episodes."""
    recorder = EpisodeRecorder()
    evaluate(scenario, policy, episodes=episodes, seed=seed, progress=False, recorder=recorder)
    power = np.stack([e.uav_power_w for e in recorder.episodes]) * 1e3  # [E, N, U] mW
    budget = np.stack([e.uav_budget_w for e in recorder.episodes]) * 1e3  # [E, N + 1, U]
    violated = np.stack([e.rate_mu <= scenario.constraints.r_min for e in recorder.episodes])  # C5
    slots = power.shape[1]
    edges = np.linspace(0, slots, parts + 1).round().astype(int)
    return {"agents": recorder.episodes[0].agents,
            "power_mw": np.stack([power[:, a:b].mean((0, 1)) for a, b in zip(edges, edges[1:])]),
            "left_mw": budget[:, slots // 2].mean(0),
            "violations": np.array([violated[:, a:b].sum(1).mean() for a, b in zip(edges, edges[1:])]),
            "cumulative_mw": power.cumsum(1).mean(0)}


def table(name, result):
    """The markdown rows of one policy: a row per UAV, then the violations."""
    rows = [f"| {name}, {agent} | " + " | ".join(f"{p:.1f}" for p in result["power_mw"][:, u])
            + f" | {result['left_mw'][u]:.0f} |" for u, agent in enumerate(result["agents"])]
    rows.append(f"| {name}, MU-rate violations (slots) | " + " | ".join(f"{v:.1f}" for v in result["violations"])
                + f" | {result['violations'].sum():.1f} in all |")
    return rows


def plot(results, total_mw, path):
    """Each UAV's mean power spent by each slot, one panel per UAV, every policy a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = next(iter(results.values()))["agents"]
    fig, axes = plt.subplots(1, len(agents), figsize=(5 * len(agents), 3.6), sharey=True, squeeze=False)
    for u, (ax, agent) in enumerate(zip(axes[0], agents)):
        for name, result in results.items():
            spent = result["cumulative_mw"][:, u]
            ax.plot(np.arange(1, len(spent) + 1), spent, label=name)
        ax.axhline(total_mw, color="grey", linestyle=":", linewidth=1)
        ax.set(title=agent, xlabel="slot", ylabel="power spent so far (mW)" if u == 0 else None)
    axes[0][0].legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", metavar="RUN", help="trained run folders")
    parser.add_argument("--policy", default="hover", help="comma-separated planners (default hover; '' for none)")
    parser.add_argument("--scenario", default="budget", help="the planners' scenario (default budget)")
    parser.add_argument("--seed", type=int, default=3000, help="first episode seed (default 3000, the screening seeds)")
    parser.add_argument("--episodes", type=int, default=10, help="episodes (default 10)")
    parser.add_argument("--parts", type=int, default=10, help="parts the episode is cut into (default 10)")
    parser.add_argument("--plot", type=Path, help="also draw each UAV's power spent by slot to this image")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.parts < 1:
        parser.error("--episodes and --parts must be at least 1")
    subjects = {}
    if args.runs:
        from marjam.learning.trained import LearnedPolicy, load_trained

        for run in args.runs:
            trained = load_trained(run)
            subjects[Path(run).name] = (trained.scenario, LearnedPolicy(trained.agent, trained.inputs(trained.scenario),
                                                                         trained.normalisers))
    for name in filter(None, args.policy.split(",")):
        try:
            policy, scenario = make_policy(name, load_scenario(args.scenario), seed=0)
        except (KeyError, ValueError) as exc:
            parser.error(f"--policy {name}: {exc}")
        subjects[name] = (scenario, policy)
    if not subjects:
        parser.error("name a RUN or a --policy")
    results, total = {}, None
    for name, (scenario, policy) in subjects.items():
        if args.parts > scenario.time.slots:
            parser.error(f"--parts {args.parts}: more parts than the episode's {scenario.time.slots} slots")
        results[name] = spending(scenario, policy, args.episodes, args.seed, args.parts)
        total = scenario.constraints.p_total_mw
    print(f"mean transmit power per {100 // args.parts}% of the episode (mW), and the budget left half-way; "
          f"{args.episodes} episodes from seed {args.seed}, each UAV's budget {total:g} mW")
    print("\n| policy, UAV | " + " | ".join(f"part {i + 1}" for i in range(args.parts)) + " | left half-way (mW) |")
    print("|---|" + "---:|" * (args.parts + 1))
    for name, result in results.items():
        print("\n".join(table(name, result)))
    if args.plot:
        plot(results, total, args.plot)


if __name__ == "__main__":
    sys.exit(main())
