"""Training throughput of marjam's algorithms, and marjam's SAC beside Stable-Baselines3's SAC.

    python benchmarks/train_throughput.py [--steps 2000] [--envs 8] [--scenarios approach,extended]
                                          [--algos sac-cvae,sac,ddpg,td3,ppo] [--markdown]
    python benchmarks/train_throughput.py --compare-sb3 [--steps 20000] [--seeds 0,1,2] [--markdown]

Default mode: env steps per second of each algorithm in a real
`marjam.learning.Trainer` run (the per-agent actor layout, the LSTM Eve
predictor on, its own training before the timer not counted), one update of
batch 128 per env step for the off-policy algorithms: the paper's settings, not
the fast defaults (whose rates are in `marjam.runs.methods`' `train_rate`s and
benchmarks/README.md, "Time to quality").  The trainer first collects its
random warm-up transitions (not timed), then runs `--steps` env steps with
updates; the time of the closing evaluation is measured separately and
subtracted.

`--compare-sb3`: the same budget for three subjects, trained from scratch one
after another in this process, each seed in turn, and each then evaluated by
marjam's protocol (10 episodes, seeds 1000-1009, deterministic actions):

- marjam SAC and marjam SAC-CVAE (`Trainer`, `--envs` copies, the joint actor
  layout, the predictor off: one actor on the global state, as SB3 sees it);
- SB3's SAC on `marjam.wrappers.JointGymEnv` (the same global state, the joint
  action), `--sb3-envs` copies in a `DummyVecEnv`, observations normalised by
  `VecNormalize` (marjam normalises its inputs by running statistics too).

Shared: [256, 256] networks, batch 128, gamma 0.9, lr 3e-4, tau 0.005, one
gradient update per env step, a buffer of 200,000, `--warmup` env steps of
random actions first (not timed), the automatic entropy temperature; each
library keeps its own other defaults (SB3: initial temperature 1, ours 0.1).
One difference is of definitions: JointGymEnv reports the episode's end as a
truncation, which SB3 bootstraps across; marjam's trainer treats it as the end
of the objective's horizon.
"""

import argparse
import datetime
import platform
import time

import numpy as np
import torch

from marjam.learning import TrainConfig, Trainer
from marjam.learning.algorithms import ALGORITHMS
from marjam.learning.algorithms import algo_config_for
from marjam.runs.settings import preset
from marjam.learning.ppo import PPOConfig

WARMUP = 512
EVAL_EPISODES = 10


def paper_config(algo):
    """The algorithm's config at the paper's batch of 128 (this benchmark's shared settings, not the
    fast defaults': `marjam.learning.presets`)."""
    return algo_config_for(algo, preset("paper").algorithm.get(algo))


def measure(scenario, algo, steps, envs, actor, threads):
    """(env steps/s, updates) of our trainer on `steps` timed env steps after a warm-up: off-policy,
    random actions and no update; PPO, one whole rollout and its update, and `steps` rounded up to
    whole rollouts, so the timed window holds every rollout's update."""
    warmup = WARMUP
    if algo == "ppo":
        warmup = PPOConfig.rollout_steps
        steps = -(-steps // warmup) * warmup
    config = TrainConfig(algo=algo, steps=warmup, envs=envs, actor=actor, threads=threads, learning_starts=warmup,
                         eval_every=10**9, eval_episodes=2, predictor=True, predictor_episodes=20,
                         predictor_epochs=5, updates_per_step=1.0)  # every algorithm with the LSTM, as the table was measured
    trainer = Trainer(scenario, config, algo_config=paper_config(algo), progress=False)
    trainer.train()
    start = time.perf_counter()
    trainer.evaluate(episodes=2)
    evaluation_s = time.perf_counter() - start
    trainer.config.steps = warmup + steps
    start = time.perf_counter()
    trainer.train()
    elapsed = time.perf_counter() - start - evaluation_s
    return (trainer.env_steps - warmup) / elapsed, trainer.agent.updates


def train_ours(algo, scenario, steps, warmup, envs, seed, threads, actor):
    """(env steps/s after the warm-up, final evaluation) of one marjam training run."""
    config = TrainConfig(algo=algo, steps=warmup, envs=envs, seed=seed, actor=actor, threads=threads,
                         learning_starts=warmup, eval_every=10**9, eval_episodes=EVAL_EPISODES, predictor=False,
                         updates_per_step=1.0)
    trainer = Trainer(scenario, config, algo_config=paper_config(algo), progress=False)
    trainer.train()  # random actions only, no update
    start = time.perf_counter()
    trainer.evaluate()
    evaluation_s = time.perf_counter() - start
    trainer.config.steps = steps
    start = time.perf_counter()
    result = trainer.train()  # ends with the final evaluation, whose time is taken off
    return (trainer.env_steps - warmup) / (time.perf_counter() - start - evaluation_s), result


def train_sb3(scenario, steps, warmup, envs, seed, threads):
    """(env steps/s after the warm-up, final evaluation) of one Stable-Baselines3 SAC run."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from marjam.evaluation import evaluate
    from marjam.wrappers import JointActionPolicy, JointGymEnv

    torch.set_num_threads(threads)
    venv = VecNormalize(DummyVecEnv([lambda: JointGymEnv(scenario) for _ in range(envs)]),
                        norm_obs=True, norm_reward=False, gamma=0.9)
    model = SAC("MlpPolicy", venv, policy_kwargs={"net_arch": [256, 256]}, batch_size=128, gamma=0.9,
                learning_rate=3e-4, tau=0.005, buffer_size=200_000, learning_starts=warmup, train_freq=1,
                gradient_steps=envs, seed=seed, verbose=0)
    model.learn(total_timesteps=warmup)
    start = time.perf_counter()
    model.learn(total_timesteps=steps - warmup, reset_num_timesteps=False)
    rate = (model.num_timesteps - warmup) / (time.perf_counter() - start)
    venv.training = False  # freeze the observation statistics for the evaluation
    policy = JointActionPolicy(lambda states: model.predict(venv.normalize_obs(states), deterministic=True)[0],
                               name="sb3-sac")
    return rate, evaluate(scenario, policy, EVAL_EPISODES, seed=1000, progress=False)


def print_table(header, rows, markdown, align):
    if markdown:
        print("| " + " | ".join(header) + " |")
        print("| " + " | ".join("---:" if a == "r" else "---" for a in align) + " |")
        for row in rows:
            print("| " + " | ".join(row) + " |")
    else:
        widths = [max(len(r[i]) for r in rows + [header]) for i in range(len(header))]
        for row in [header] + rows:
            print("  ".join(c.rjust(w) if a == "r" else c.ljust(w) for c, w, a in zip(row, widths, align)))


def machine_line(threads):
    return (f"date: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; "
            f"{platform.processor() or platform.machine()}; torch {torch.__version__}, {threads} thread(s)")


def compare_sb3(args):
    subjects = [("marjam sac", lambda seed: train_ours("sac", args.scenario, args.steps, args.warmup, args.envs,
                                                       seed, args.threads, args.actor)),
                ("marjam sac-cvae", lambda seed: train_ours("sac-cvae", args.scenario, args.steps, args.warmup,
                                                            args.envs, seed, args.threads, args.actor)),
                ("sb3 sac", lambda seed: train_sb3(args.scenario, args.steps, args.warmup, args.sb3_envs, seed,
                                                   args.threads))]
    runs = {name: [] for name, _ in subjects}
    for seed in args.seeds:
        for name, run in subjects:
            rate, result = run(seed)
            m = result["metrics"]
            runs[name].append((rate, m["total_reward"]["mean"], m["total_secrecy_rate"]["mean"],
                               m["total_energy_j"]["mean"]))
            print(f"  {name}, seed {seed}: {rate:,.1f} env steps/s, total reward "
                  f"{m['total_reward']['mean']:.1f} ± {m['total_reward']['std']:.1f}, total secrecy "
                  f"{m['total_secrecy_rate']['mean']:.1f} bit/s/Hz", flush=True)
    sb3_rate = np.mean([r[0] for r in runs["sb3 sac"]])
    print(machine_line(args.threads) + f"; {args.scenario}, {args.steps:,} env steps per run ({args.warmup:,} random "
          f"first), seeds {','.join(map(str, args.seeds))}; marjam {args.envs} copies, {args.actor} actor, no "
          f"predictor; SB3 {args.sb3_envs} copies; [256, 256], batch 128, 1 update per env step; evaluation: "
          f"{EVAL_EPISODES} episodes, seeds 1000+")
    header = ("subject", "env steps/s (mean over seeds)", "x SB3 SAC", "final total reward, per seed",
              "mean ± std over seeds", "final total secrecy rate (bit/s/Hz)", "total energy (J)")
    rows = []
    for name, values in runs.items():
        rates, rewards, secrecy, energy = (np.array(v) for v in zip(*values))
        spread = rewards.std(ddof=1) if len(rewards) > 1 else 0.0
        rows.append((name, f"{rates.mean():,.1f}", f"{rates.mean() / sb3_rate:.2f}x",
                     ", ".join(f"{r:.1f}" for r in rewards), f"{rewards.mean():.1f} ± {spread:.1f}",
                     f"{secrecy.mean():.1f}", f"{energy.mean():,.0f}"))
    print_table(header, rows, args.markdown, "lrrrrrr")


def throughput(args):
    rows = []
    for scenario in args.scenarios.split(","):
        for algo in args.algos.split(","):
            rate, updates = measure(scenario, algo, args.steps, args.envs, args.actor, args.threads)
            rows.append((algo, scenario, f"{rate:,.1f}", f"{1e3 / rate:.2f}", f"{updates:,}"))
            print(f"  {algo} on {scenario}: {rate:,.1f} env steps/s", flush=True)
    print(machine_line(args.threads) + f"; {args.envs} copies, {args.actor} actors, [256, 256], off-policy: batch "
          f"128 and 1 update per env step; PPO: rollouts of {PPOConfig.rollout_steps} env steps, "
          f"{PPOConfig.epochs} epochs of minibatches of {PPOConfig.batch_size}")
    print_table(("algorithm", "scenario", "env steps/s", "ms per env step", "updates"), rows, args.markdown, "llrrr")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare-sb3", action="store_true",
                        help="train marjam's SAC, SAC-CVAE and SB3's SAC on the same budget, side by side")
    parser.add_argument("--steps", type=int, help="env steps per measurement: timed ones (default 2000), or "
                                                  "with --compare-sb3 the whole run (default 20000)")
    parser.add_argument("--envs", type=int, default=8, help="copies marjam steps at once (default 8)")
    parser.add_argument("--scenarios", default="approach,extended")
    parser.add_argument("--algos", default=",".join(ALGORITHMS))
    parser.add_argument("--actor", choices=("per-agent", "joint"),
                        help="actor layout (default per-agent; joint with --compare-sb3, as SB3 sees the team)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1, as the trainer)")
    parser.add_argument("--scenario", default="approach", help="--compare-sb3: the scenario (default approach)")
    parser.add_argument("--seeds", type=lambda s: [int(x) for x in s.split(",")], default=[0, 1, 2],
                        help="--compare-sb3: seeds, one run of each subject per seed (default 0,1,2)")
    parser.add_argument("--warmup", type=int, default=2000,
                        help="--compare-sb3: env steps of random actions before the first update (default 2000)")
    parser.add_argument("--sb3-envs", type=int, default=1, help="--compare-sb3: SB3's copies (default 1)")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    if args.compare_sb3:
        args.steps = args.steps or 20_000
        args.actor = args.actor or "joint"
        compare_sb3(args)
    else:
        args.steps = args.steps or 2000
        args.actor = args.actor or "per-agent"
        throughput(args)


if __name__ == "__main__":
    main()
