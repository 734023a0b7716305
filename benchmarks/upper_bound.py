"""The offline upper bound (`marjam.analysis.upper_bound`): its time per episode, alone and in
a batch of episodes, how it converges with the iterations, and whether it depends on whose
trajectory came with the episode.

For each scenario, on the heuristic's episodes at seeds SEED, SEED + 1, ... (not the test
seeds: the solver's settings are chosen on these):

1. ``single``: `upper_bound` of the first episode alone, at each of ``--iterations``;
2. ``batch``: `upper_bounds` of ``--episodes`` episodes in one batch at the last of
   ``--iterations``: seconds per episode, and the first episode's bound against its single one;
3. ``whose``: on ``--check-seed`` (default 1000, the first test episode, as issue 32 names it),
   the bound of the heuristic's episode and of a random policy's, each computed alone (no cache),
   and their ratio; the Eve and vessel tracks of the two are the same.

One process, one thread (``torch.set_num_threads(1)``), one after another; the records go to
``--out`` (one JSON file per scenario) and a markdown table is printed.

    python benchmarks/upper_bound.py [--scenarios approach,retreat,extended] [--episodes 10]
                                     [--iterations 600,1200,2000] [--seed 2000] [--check-seed 1000]
                                     [--out benchmarks/records/upper_bound]
"""

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from marjam.analysis.upper_bound import planner_episodes, upper_bound, upper_bounds
from marjam.scenario import load_scenario


def timed(fn):
    begun = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - begun


def measure(name, episodes, iterations, seed, check_seed):
    scenario = load_scenario(name)
    heuristic = planner_episodes(scenario, "heuristic", seed, episodes, policy_seed=0)
    record = {"scenario": name, "seed": seed, "episodes": episodes, "single": [], "date": str(datetime.date.today()),
              "machine": platform.processor() or platform.machine()}
    for limit in iterations:
        bound, wall = timed(lambda limit=limit: upper_bound(scenario, heuristic[0], limit))
        record["single"].append({"iterations": limit, "wall_s": wall, "bound": bound.total_reward,
                                 "warm_start": bound.warm_start, "warm_starts": bound.warm_starts})
        print(f"{name}: alone, {limit} iterations: {bound.total_reward:.2f} in {wall:.1f} s "
              f"(from {bound.warm_start})", file=sys.stderr)
    bounds, wall = timed(lambda: upper_bounds(scenario, heuristic, iterations[-1]))
    record["batch"] = {"iterations": iterations[-1], "wall_s": wall, "s_per_episode": wall / episodes,
                       "bounds": [b.total_reward for b in bounds], "mean_bound": float(np.mean([b.total_reward
                                                                                                for b in bounds]))}
    print(f"{name}: {episodes} episodes in one batch: {wall / episodes:.1f} s per episode", file=sys.stderr)
    own = planner_episodes(scenario, "heuristic", check_seed, policy_seed=0)[0]
    other = planner_episodes(scenario, "random", check_seed, policy_seed=3)[0]
    same_tracks = bool(np.array_equal(own.eve_pos, other.eve_pos) and np.array_equal(own.mu_pos, other.mu_pos))
    from_heuristic = upper_bound(scenario, own, iterations[-1])
    from_random = upper_bound(scenario, other, iterations[-1])
    record["whose"] = {"seed": check_seed, "same_tracks": same_tracks, "iterations": iterations[-1],
                       "heuristic": from_heuristic.total_reward, "random": from_random.total_reward,
                       "ratio": from_random.total_reward / from_heuristic.total_reward}
    print(f"{name}: seed {check_seed}: from the heuristic's episode {from_heuristic.total_reward:.2f}, "
          f"from a random policy's {from_random.total_reward:.2f}", file=sys.stderr)
    return record


def markdown(records):
    lines = [("| scenario | iterations | alone: bound, s | batch of K: s per episode | seed-1000 bound from the "
              "heuristic's / a random episode |"), "|---|---|---|---|---|"]
    for r in records:
        alone = "; ".join(f"{s['iterations']:,}: {s['bound']:.1f}, {s['wall_s']:.0f} s" for s in r["single"])
        w = r["whose"]
        lines.append(f"| {r['scenario']} | {r['batch']['iterations']:,} | {alone} | K = {r['episodes']}: "
                     f"{r['batch']['s_per_episode']:.1f} s | {w['heuristic']:.2f} / {w['random']:.2f} "
                     f"({100 * (w['ratio'] - 1):+.2f}%) |")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="approach,retreat,extended")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--iterations", default="600,1200,2000")
    parser.add_argument("--seed", type=int, default=2000)
    parser.add_argument("--check-seed", type=int, default=1000)
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "records" / "upper_bound")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    iterations = [int(i) for i in args.iterations.split(",")]
    records = []
    for name in args.scenarios.split(","):
        records.append(measure(name, args.episodes, iterations, args.seed, args.check_seed))
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / f"{name}.json").write_text(json.dumps(records[-1], indent=2) + "\n")
    print(markdown(records))


if __name__ == "__main__":
    main()
