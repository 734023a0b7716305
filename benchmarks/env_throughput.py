"""Environment throughput: env steps per second of marjam against MPE and VMAS.

Measured one after another in this one process:

1. marjam's PettingZoo `ParallelEnv` on `approach` and `extended`;
2. marjam's `BatchedSimulator` on `approach` and `extended` at each batch size B
   (env steps/s = B x batched steps/s);
3. reference points, where installed (``pip install -e .[bench]``): PettingZoo
   MPE `simple_spread` (package `mpe2`) as a parallel env, and VMAS
   `simple_spread` on the CPU at the same batch sizes;
4. the ratios ParallelEnv(approach) / MPE and BatchedSimulator(approach, B) / VMAS(B),
   beside their targets.

Every subject is stepped with actions generated before the timer starts (a
pre-generated list, cycled through), and episode resets happen inside the
timed loop: marjam's `ParallelEnv` and MPE are reset when `env.agents` is
empty, the `BatchedSimulator` resets its copies itself (autoreset), VMAS is
given ``max_steps`` (it has no autoreset of its own) and reset where
``done``: with `reset()` when every copy is done, else `reset_at(i)` per copy.
Each subject is warmed up first (one episode end crossed, numba compiled).

    python benchmarks/env_throughput.py [--seconds 3] [--batch-sizes 1,64,1024,8192] [--repeat 1]
                                        [--no-reference] [--markdown]
"""

import argparse
import datetime
import importlib.metadata
import itertools
import os
import platform
import sys
import time
import warnings

import numpy as np

import marjam

MPE_CYCLES = 25  # simple_spread's usual episode length, used for MPE and VMAS alike
N_ACTION_SETS = 16  # pre-generated (batched) action sets, cycled through
N_ACTION_DICTS = 256  # pre-generated action dicts for the single envs
TARGETS = {"parallel": 3.0, "batched": {64: 5.0, 8192: 2.0}}


def measure(fn, seconds, warmup_calls=0, repeat=1):
    """Calls of `fn` per second over one window of about `seconds`, after
    `warmup_calls` untimed calls; with `repeat` > 1, the best of that many windows."""
    for _ in range(warmup_calls):
        fn()
    best = 0.0
    for _ in range(repeat):
        calls = 0
        start = time.perf_counter()
        deadline = start + seconds
        while True:
            fn()
            calls += 1
            now = time.perf_counter()
            if now >= deadline:
                break
        best = max(best, calls / (now - start))
    return best


# --- subjects: each returns (step, warm-up calls, env steps per call) -------
def single_env_stepper(env, episode_len, seed=0):
    """A PettingZoo parallel env, reset when `env.agents` is empty."""
    env.reset(seed=seed)
    agents = list(env.possible_agents)
    for agent in agents:
        env.action_space(agent).seed(seed)
    actions = [{a: env.action_space(a).sample() for a in agents} for _ in range(N_ACTION_DICTS)]
    next_actions = itertools.cycle(actions).__next__

    def step():
        if not env.agents:
            env.reset()
        env.step(next_actions())

    return step, episode_len + 1, 1


def marjam_parallel_env(scenario):
    env = marjam.parallel_env(scenario, seed=0)
    return single_env_stepper(env, env.scenario.time.slots)


def marjam_batched(scenario, batch):
    sim = marjam.BatchedSimulator(scenario, batch, seed=0, autoreset=True)
    sim.reset()
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1.0, 1.0, (batch, len(sim.agents), 4)) for _ in range(N_ACTION_SETS)]
    next_actions = itertools.cycle(actions).__next__

    def step():
        sim.step(next_actions())

    return step, sim.slots + 1, batch


def mpe_simple_spread():
    try:  # mpe2 1.2 renamed the environment simple_spread_v4; earlier releases ship simple_spread_v3
        from mpe2 import simple_spread_v4 as simple_spread
    except ImportError:
        from mpe2 import simple_spread_v3 as simple_spread

    env = simple_spread.parallel_env(N=3, continuous_actions=True, max_cycles=MPE_CYCLES)
    return single_env_stepper(env, MPE_CYCLES)


def vmas_simple_spread(batch):
    import torch
    import vmas

    env = vmas.make_env("simple_spread", num_envs=batch, device="cpu", continuous_actions=True, n_agents=3,
                        max_steps=MPE_CYCLES, seed=0)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    actions = [[torch.rand((batch, env.get_agent_action_size(agent)), generator=gen) * 2.0 - 1.0
                for agent in env.agents] for _ in range(N_ACTION_SETS)]
    next_actions = itertools.cycle(actions).__next__

    def step():
        dones = env.step(next_actions())[2]
        if dones.any():  # VMAS has no autoreset: reset the done copies (all at once when all are done)
            if dones.all():
                env.reset()
            else:
                for i in dones.nonzero().flatten().tolist():
                    env.reset_at(i)

    return step, MPE_CYCLES + 1, batch


# --- report ------------------------------------------------------------------
def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line():
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        import torch
        threads = f", torch threads {torch.get_num_threads()}"
    except ImportError:
        threads = ""
    return f"{cpu_model()}, {cores} cores{threads}; {platform.system()} {platform.release()}"


def versions_line():
    parts = [f"python {platform.python_version()}"]
    for dist in ("marjam", "numpy", "numba", "torch", "pettingzoo", "mpe2", "vmas"):
        try:
            parts.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            parts.append(f"{dist} (not installed)")
    return ", ".join(parts)


def busy_cpu_seconds():
    """(CPU-seconds busy on the whole machine, CPU-seconds of this process, wall time), or None."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    busy = sum(fields) - fields[3] - (fields[4] if len(fields) > 4 else 0)  # all but idle and iowait
    own = os.times()
    return busy / os.sysconf("SC_CLK_TCK"), own.user + own.system, time.perf_counter()


def installed(module):
    try:
        __import__(module)
        return True
    except ImportError:
        return False


def fmt_rate(rate):
    return "—" if rate is None else f"{rate:,.0f}"


def fmt_ratio(ours, theirs, reference):
    if ours is None or theirs is None:
        return "—"
    return f"{ours / theirs:.2f}x {reference}"


def fmt_target(ours, theirs, target):
    if target is None:
        return ""
    verdict = "" if ours is None or theirs is None else (" met" if ours / theirs >= target else " MISSED")
    return f">= {target:g}x{verdict}"


def print_table(rows, markdown):
    header = ("subject", "scenario", "B", "env steps/s", "ratio", "target")
    if markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "|".join([" --- ", " --- ", " ---: ", " ---: ", " ---: ", " --- "]) + "|")
        for row in rows:
            print("| " + " | ".join(row) + " |")
        return
    widths = [max(len(str(r[i])) for r in (header, *rows)) for i in range(len(header))]
    right = (False, False, True, True, True, False)
    for row in (header, None, *rows):
        if row is None:
            print("  ".join("-" * w for w in widths))
            continue
        print("  ".join(c.rjust(w) if r else c.ljust(w) for c, w, r in zip(row, widths, right)).rstrip())


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per measurement (default 3)")
    parser.add_argument("--batch-sizes", default="1,64,1024,8192",
                        help="comma-separated batch sizes B (default 1,64,1024,8192)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="timed windows per measurement, the best one reported (default 1)")
    parser.add_argument("--no-reference", action="store_true", help="skip the MPE and VMAS reference points")
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = parser.parse_args(argv)
    batches = [int(b) for b in args.batch_sizes.split(",") if b.strip()]
    seconds = args.seconds

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    warnings.filterwarnings("ignore")  # VMAS and gym print deprecation chatter
    notes = []
    have_mpe = have_vmas = False
    if args.no_reference:
        notes.append("reference points skipped (--no-reference)")
    else:
        have_mpe, have_vmas = installed("mpe2"), installed("vmas")
        for name, have in (("mpe2", have_mpe), ("vmas", have_vmas)):
            if not have:
                notes.append(f"{name} not installed: its reference point is skipped (pip install -e .[bench])")

    def rate(what, subject):
        print(f"  measuring {what} ...", file=sys.stderr, flush=True)
        step, warmup_calls, steps_per_call = subject
        return steps_per_call * measure(step, seconds, warmup_calls, args.repeat)

    busy_start = busy_cpu_seconds()
    # One after another, in this order.
    pz = {s: rate(f"marjam ParallelEnv {s}", marjam_parallel_env(s)) for s in ("approach", "extended")}
    batched = {(s, b): rate(f"marjam BatchedSimulator {s} B={b}", marjam_batched(s, b))
               for s in ("approach", "extended") for b in batches}
    mpe = rate("MPE simple_spread", mpe_simple_spread()) if have_mpe else None
    vmas_rates = {b: rate(f"VMAS simple_spread B={b}", vmas_simple_spread(b)) for b in batches} if have_vmas else {}
    busy_end = busy_cpu_seconds()

    rows = []
    for scenario in ("approach", "extended"):
        ours = pz[scenario]
        ref = scenario == "approach" and not args.no_reference
        rows.append(("marjam ParallelEnv", scenario, "1", fmt_rate(ours),
                     fmt_ratio(ours, mpe, "MPE") if ref else "",
                     fmt_target(ours, mpe, TARGETS["parallel"]) if ref else ""))
    for scenario in ("approach", "extended"):
        for b in batches:
            ours = batched[scenario, b]
            ref = scenario == "approach" and not args.no_reference
            theirs = vmas_rates.get(b)
            rows.append(("marjam BatchedSimulator", scenario, str(b), fmt_rate(ours),
                         fmt_ratio(ours, theirs, f"VMAS({b})") if ref else "",
                         fmt_target(ours, theirs, TARGETS["batched"].get(b)) if ref else ""))
    if have_mpe:
        rows.append(("MPE (mpe2) parallel_env", f"simple_spread N=3, {MPE_CYCLES} cycles", "1", fmt_rate(mpe),
                     "", ""))
    if have_vmas:
        for b in batches:
            rows.append(("VMAS, CPU", f"simple_spread n=3, {MPE_CYCLES} steps", str(b), fmt_rate(vmas_rates[b]),
                         "", ""))

    when = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    command = "python benchmarks/env_throughput.py " + " ".join(sys.argv[1:] if argv is None else argv)
    lead = "- " if args.markdown else ""
    print(f"{lead}date: {when}")
    print(f"{lead}machine: {machine_line()}")
    print(f"{lead}versions: {versions_line()}")
    print(f"{lead}command: `{command.strip()}`" if args.markdown else f"command: {command.strip()}")
    windows = f"best of {args.repeat} windows of {seconds:g} s" if args.repeat > 1 else f"{seconds:g} s"
    print(f"{lead}{windows} per measurement; actions pre-generated; resets inside the timed loop")
    if busy_start is not None and busy_end is not None:
        (all0, own0, t0), (all1, own1, t1) = busy_start, busy_end
        other, cores = max(0.0, (all1 - all0) - (own1 - own0)), os.cpu_count() or 1
        print(f"{lead}other processes used {other:.1f} CPU-s during the {t1 - t0:.0f} s of measurements "
              f"({100 * other / ((t1 - t0) * cores):.0f}% of {cores} cores): the threaded figures suffer most")
    for note in notes:
        print(f"{lead}note: {note}")
    print()
    print_table(rows, args.markdown)


if __name__ == "__main__":
    main()
