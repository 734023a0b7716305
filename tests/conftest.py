"""Shared scenario builders: small, hand-checkable variants of the shipped scenarios."""

import dataclasses as dc
import os

import pytest

from marjam.episodes import EpisodeRecorder
from marjam.evaluation import evaluate
from marjam.policies import make_policy
from marjam.scenario import SeaState, load_scenario


def replace_in(obj, **changes):
    """dataclasses.replace that reaches nested fields: replace_in(s, **{"channel.u2v.rician_k": 0})."""
    nested = {}
    direct = {}
    for key, value in changes.items():
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[head] = value
    for head, sub in nested.items():
        direct[head] = replace_in(getattr(obj, head), **sub)
    return dc.replace(obj, **direct)


def recorded_episode(scenario, policy, seed):
    """The one evaluation episode of `policy` on `scenario` from `seed`, as `EpisodeRecorder` keeps it."""
    recorder = EpisodeRecorder()
    evaluate(scenario, policy, episodes=1, seed=seed, progress=False, recorder=recorder)
    return recorder.episodes[0]


def short_episode(policy_name, slots, seed=7):
    """A real `slots`-slot episode of a planner (`make_policy`) on the approach scenario (2 UAVs, 1 Eve)."""
    scenario = load_scenario("approach")
    scenario = dc.replace(scenario, time=dc.replace(scenario.time, slots=slots))
    policy, scenario = make_policy(policy_name, scenario, seed=0)
    return recorded_episode(scenario, policy, seed)


def spec3_geometry(jamming=True):
    """The hand-checkable geometry of docs/MODEL.md, "Channels and rates": LOS, no fading or shadowing, everything still.

    Alice (150, 200, 60), Bob (250, 450, 60), a static Eve at (240, 440, 60), the
    MU held at (150, 300, 0) by a calm sea and zero surge speed.  P_max is 20 mW (the `budget`
    scenario's), so that the power action 0 is the 10 dBm of docs/MODEL.md, "Channels and rates".
    """
    s = load_scenario("approach")
    s = replace_in(s, **{"channel.u2v.shadowing_std_db": 0.0, "channel.u2v.small_scale_fading": False,
                         "vessel.surge_speed_mps": 0.0, "vessel.sea_state": SeaState(0.0, 0.0, 0.0, 6.0),
                         "vessel.bank_size": 1, "jamming": jamming,
                         "constraints.p_max_mw": 20.0})
    return dc.replace(s, alice=dc.replace(s.alice, start=(150.0, 200.0, 60.0)),
                      bobs=(dc.replace(s.bobs[0], start=(250.0, 450.0, 60.0)),),
                      eves=(dc.replace(s.eves[0], pattern="static"),))


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_pytests_temp(tmp_path_factory):
    """Stable-Baselines3 makes an empty log folder in the system's temp dir at every `learn`
    unless SB3_LOGDIR names one: the tests' (and their example subprocesses') go in pytest's."""
    os.environ.setdefault("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3")))


@pytest.fixture
def spec3():
    return spec3_geometry()
