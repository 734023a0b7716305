"""How long an experiment takes: each planned run's CPU-seconds from its method's measured training
rate (`marjam.runs.methods`), and the line `marjam experiment` prints before it starts."""

from ..runs.methods import method
from ..runs.settings import TrainConfig, pace
from ..sim.layout import uav_names

DEFAULT_SAMPLES_PER_STEP = 0.125 * 256
"""Replay samples per env step at the off-policy defaults (updates per step x batch), at which the
methods' `train_rate`s were measured."""
FIT_S_PER_EVE = 16.0
"""CPU-seconds of the predictor's fitting per Eve, once per scenario content (measured in
benchmarks/README.md, "Design choices, measured")."""
RATE_SHORTFALL = 2.0
"""How much longer long runs take than the methods' `train_rate`s say, which come from the
CPU-seconds of short runs on one boot: what the long runs of experiments/claims.yaml took over
their rates, pooled (benchmarks/README.md, "Design choices, measured"); not the cost of sharing
the machine, which was measured to be small."""


def estimated_seconds(plan, train):
    """CPU-seconds one planned run takes to train and evaluate, from its method's `train_rate`: an estimate."""
    episodes = train.get("eval_episodes", TrainConfig.eval_episodes)
    run, scenario = plan.run, plan.scenario
    if not run.trained:
        return method(run.algo).eval_s_per_episode * episodes
    rate = method(run.algo).train_rate * 2 / len(uav_names(scenario))
    if run.algo not in ("ppo", "torchrl-mappo"):  # the update's share scales with the replay samples per env step
        samples = (train.get("updates_per_step") or pace(scenario)["updates_per_step"]) * plan.algo_config.batch_size
        rate /= max(samples / DEFAULT_SAMPLES_PER_STEP, 0.25)
    evaluations = run.steps / train.get("eval_every", TrainConfig.eval_every) + 1
    return RATE_SHORTFALL * run.steps / rate + 0.02 * episodes * evaluations


CONFIRM_CPU_HOURS = 24 * 365.25
"""An experiment estimated to take more CPU-hours than this (a year of one CPU) starts only when
asked to (``marjam experiment --yes``): a budget or grid that large is more likely a typo."""


def estimated_cpu_seconds(experiment, plans):
    """The CPU-seconds of `plans` (the runs left), the predictor's fittings included: an estimate."""
    fits = {(p.run.scenario, p.run.weights, p.run.jamming): p.scenario.n_eves for p in plans if p.run.predictor}
    return sum(estimated_seconds(p, experiment.train) for p in plans) + FIT_S_PER_EVE * sum(fits.values())


def estimate_line(experiment, plans, workers, cpu_s=None):
    """One line: the CPU-hours of `plans` (the runs left) and the wall-clock on `workers` workers."""
    cpu_s = estimated_cpu_seconds(experiment, plans) if cpu_s is None else cpu_s
    runs, on = ("run" if len(plans) == 1 else "runs"), ("worker" if workers == 1 else "workers")
    return (f"estimate: about {cpu_s / 3600:,.1f} CPU-hours for the {len(plans)} {runs} left, so about "
            f"{cpu_s / 3600 / workers:,.1f} hours on {workers} {on} (from what runs took on a 2-core "
            "machine at the defaults; a faster machine takes less)")
