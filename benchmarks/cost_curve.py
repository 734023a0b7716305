"""How the cost of marjam grows with the number of UAVs and Eves: N jammers against M Eves, for
1 x 1 (`approach`), 3 x 3 (`extended`), 5 x 5 and 10 x 10 (`extended_5x5`, `extended_10x10`) and
20 x 20 (built here: extended_10x10's layout with ten more jammer-and-Eve pairs on a grid).

Measured one after another in this one process, one thread:

1. env steps/s of the PettingZoo `ParallelEnv` (one environment, random actions generated before
   the timer, reset inside the timed loop when the episode ends);
2. env steps/s of the `BatchedSimulator` at B = 1 and B = 1024 (B x batched steps/s, autoreset);
3. ms per gradient update of SAC and of SAC-CVAE (batch 256, the defaults: SAC without the LSTM,
   SAC-CVAE with it), on a buffer filled with the warm-up's random transitions;
4. bytes per stored transition of each (`Trainer.buffer_bytes(1)`), and the default buffer's size.

    python benchmarks/cost_curve.py [--seconds 2] [--updates 50] [--sizes 1,3,5,10,20]
                                    [--out benchmarks/records/cost_curve.json] [--plot benchmarks/cost_curve.png]
    python benchmarks/cost_curve.py --replot      # the figure again, from the record
"""

import argparse
import dataclasses
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from marjam.env import parallel_env
from marjam.learning.trainer import TrainConfig, Trainer
from marjam.scenario import load_scenario
from marjam.sim.simulator import BatchedSimulator

SHIPPED = {1: "approach", 3: "extended", 5: "extended_5x5", 10: "extended_10x10"}
PATTERNS = ("approach", "retreat", "random_walk")


def scenario_of(n):
    """The n x n scenario: a shipped one, or for n = 20 extended_10x10 with ten more pairs, each
    Eve at the centre of its jammer's 100 m x 100 m box on a grid around Alice's."""
    if n in SHIPPED:
        return load_scenario(SHIPPED[n])
    base = load_scenario("extended_10x10")
    centres = [(x, y) for y in (30, 330, 630, 930) for x in (600, 750, 900)][: n - 10]
    centres += [(x, y) for x in (30, 330) for y in (700, 850)][: n - 10 - len(centres)]
    bobs, eves = list(base.bobs), list(base.eves)
    for k, (x, y) in enumerate(centres):
        box = dataclasses.replace(base.bobs[0].box, min=(x - 50.0, y - 50.0, 50.0), max=(x + 50.0, y + 50.0, 70.0))
        bobs.append(dataclasses.replace(base.bobs[0], box=box))
        area = dataclasses.replace(base.eves[0].area, min=(0.0, 0.0), max=(1000.0, 1000.0))
        eves.append(dataclasses.replace(base.eves[0], pattern=PATTERNS[(10 + k) % 3], start=(x, y, 60.0), area=area))
    eves = [dataclasses.replace(e, area=dataclasses.replace(e.area, max=(1000.0, 1000.0))) for e in eves]
    return dataclasses.replace(base, name=f"extended_{n}x{n}", bobs=tuple(bobs), eves=tuple(eves))


def rate(fn, seconds):
    """Calls of `fn` per second over about `seconds` (after one untimed call)."""
    fn()
    calls, begun = 0, time.perf_counter()
    while time.perf_counter() - begun < seconds:
        fn()
        calls += 1
    return calls / (time.perf_counter() - begun)


def parallel_env_rate(scenario, seconds):
    env = parallel_env(scenario, seed=0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-1, 1, 4).astype(np.float32) for a in env.possible_agents} for _ in range(64)]
    state = {"i": 0}

    def step():
        if not env.agents:
            env.reset()
        env.step(actions[state["i"] % len(actions)])
        state["i"] += 1

    return rate(step, seconds)


def batched_rate(scenario, batch, seconds):
    sim = BatchedSimulator(scenario, num_envs=batch, seed=0)
    sim.reset()
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, (batch, len(sim.agents), 4)) for _ in range(8)]
    state = {"i": 0}

    def step():
        sim.step(actions[state["i"] % len(actions)])
        state["i"] += 1

    return batch * rate(step, seconds)


def update_cost(scenario, algo, updates):
    """(ms per update, bytes per stored transition, default buffer size) of `algo` at its defaults."""
    config = TrainConfig(algo=algo, steps=512, envs=8, learning_starts=512, eval_every=10 ** 6, eval_episodes=1,
                         predictor_episodes=4, predictor_epochs=1, threads=1)
    trainer = Trainer(scenario, config, progress=False, tensorboard=False)
    trainer.train()  # the warm-up's random transitions fill the buffer; no update is due yet
    learner = trainer.learner
    learner.agent.update(learner.sample())  # untimed: first-call allocations
    begun = time.perf_counter()
    for _ in range(updates):
        learner.agent.update(learner.sample())
    return 1e3 * (time.perf_counter() - begun) / updates, trainer.buffer_bytes(1), trainer.config.buffer_size


def measure(n, seconds, updates):
    scenario = scenario_of(n)
    row = {"n_jammers": len(scenario.bobs), "n_eves": scenario.n_eves, "scenario": scenario.name,
           "parallel_env_steps_per_s": parallel_env_rate(scenario, seconds),
           "batched_b1_steps_per_s": batched_rate(scenario, 1, seconds),
           "batched_b1024_steps_per_s": batched_rate(scenario, 1024, seconds)}
    for algo in ("sac", "sac-cvae"):
        ms, per, size = update_cost(scenario, algo, updates)
        key = algo.replace("-", "_")
        row |= {f"{key}_update_ms": ms, f"{key}_bytes_per_transition": per, f"{key}_default_buffer": size}
    print(f"{n} x {n}: {json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in row.items()})}",
          file=sys.stderr)
    return row


def markdown(rows):
    head = ("| N x M | N + M | ParallelEnv steps/s | BatchedSimulator B = 1 | B = 1024 | SAC update (ms) | "
            "SAC-CVAE update (ms) | bytes/transition SAC | SAC-CVAE (LSTM) |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(f"| {r['n_jammers']} x {r['n_eves']} | {r['n_jammers'] + r['n_eves']} | "
                     f"{r['parallel_env_steps_per_s']:,.0f} | {r['batched_b1_steps_per_s']:,.0f} | "
                     f"{r['batched_b1024_steps_per_s']:,.0f} | {r['sac_update_ms']:.1f} | "
                     f"{r['sac_cvae_update_ms']:.1f} | {r['sac_bytes_per_transition']:,} | "
                     f"{r['sac_cvae_bytes_per_transition']:,} |")
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["n_jammers"] + r["n_eves"] for r in rows])
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    series = [("ParallelEnv", "parallel_env_steps_per_s"), ("BatchedSimulator, B = 1", "batched_b1_steps_per_s"),
              ("BatchedSimulator, B = 1024", "batched_b1024_steps_per_s")]
    for label, key in series:  # time per env step: linear growth is a straight line on log-log axes of slope 1
        axes[0].loglog(x, [1e6 / r[key] for r in rows], "o-", label=label)
    axes[0].loglog(x, 1e6 / rows[0]["batched_b1024_steps_per_s"] * x / x[0], "k:", label="linear in N + M")
    axes[0].set(xlabel="N + M", ylabel="µs per env step", title="Simulator cost per env step")
    for label, key in (("SAC", "sac_update_ms"), ("SAC-CVAE", "sac_cvae_update_ms")):
        axes[1].loglog(x, [r[key] for r in rows], "o-", label=label)
    axes[1].set(xlabel="N + M", ylabel="ms per update (batch 256)", title="Gradient update")
    for label, key in (("SAC (no LSTM)", "sac_bytes_per_transition"),
                       ("SAC-CVAE (LSTM)", "sac_cvae_bytes_per_transition")):
        axes[2].loglog(x, [r[key] for r in rows], "o-", label=label)
    axes[2].set(xlabel="N + M", ylabel="bytes per stored transition", title="Replay memory")
    for ax in axes:
        ax.set_xticks(x, [str(v) for v in x])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--sizes", default="1,3,5,10,20")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "records" / "cost_curve.json")
    parser.add_argument("--plot", type=Path, default=Path(__file__).parent / "cost_curve.png")
    parser.add_argument("--replot", action="store_true", help="draw --plot from the record --out, measure nothing")
    args = parser.parse_args(argv)
    if args.replot:
        rows = json.loads(args.out.read_text())["rows"]
    else:
        torch.set_num_threads(1)
        rows = [measure(int(n), args.seconds, args.updates) for n in args.sizes.split(",")]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"date": str(datetime.date.today()), "machine": platform.machine(),
                                        "rows": rows}, indent=2) + "\n")
    plot(rows, args.plot)
    print(markdown(rows))


if __name__ == "__main__":
    main()
