"""Property-based checks: over random valid scenarios and extreme actions the invariants hold."""

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import marjam
from marjam.scenario import EVE_PATTERNS, scenario_from_dict

coordinate = st.floats(0.0, 400.0)
extreme = st.sampled_from([-1e9, -1.0, -0.5, 0.0, 1e-12, 0.5, 1.0, 1e9])


@st.composite
def boxes(draw):
    low = [draw(coordinate), draw(coordinate), draw(st.floats(10.0, 80.0))]
    size = [draw(st.floats(0.0, 150.0)), draw(st.floats(0.0, 150.0)), draw(st.floats(0.0, 40.0))]
    return {"min": low, "max": [lo + d for lo, d in zip(low, size)]}


@st.composite
def eves(draw):
    pattern = draw(st.sampled_from(EVE_PATTERNS))
    lo = draw(st.floats(20.0, 60.0))
    band = [lo, lo + draw(st.floats(0.0, 30.0))]
    start = [draw(st.floats(0.0, 500.0)), draw(st.floats(0.0, 600.0)), band[0]]
    eve = {"pattern": pattern, "start": start, "altitude_m": band, "speed_mps": draw(st.floats(0.0, 8.0)),
           "memory": draw(st.floats(0.05, 0.95)), "heading_std_rad": draw(st.floats(0.0, 1.0))}
    if pattern == "waypoints":
        eve["waypoints"] = [[draw(st.floats(0.0, 500.0)), draw(st.floats(0.0, 600.0))] for _ in range(2)]
    return eve


@st.composite
def scenarios(draw):
    def uav():
        box = draw(boxes())
        return {"box": box, "start": "random"}

    p_min = draw(st.floats(0.0, 10.0))
    return scenario_from_dict({
        "name": "hypothesis",
        "jamming": draw(st.booleans()),
        "time": {"slots": draw(st.integers(1, 12)), "slot_s": draw(st.floats(0.1, 3.0))},
        "constraints": {"p_min_mw": p_min, "p_max_mw": p_min + draw(st.floats(0.0, 30.0)),
                        "p_total_mw": draw(st.floats(0.0, 200.0)),
                        "eve_min_distance_to_alice_m": draw(st.floats(0.0, 60.0))},
        "channel": {"u2v": {"small_scale_fading": draw(st.booleans()),
                            "shadowing_std_db": draw(st.floats(0.0, 8.0))}},
        "alice": uav(),
        "bobs": [uav() for _ in range(draw(st.integers(1, 3)))],
        "eves": draw(st.lists(eves(), min_size=1, max_size=3)),
        "observation": {"eve_detect_prob": draw(st.floats(0.0, 1.0)), "history": draw(st.integers(1, 4))},
        "vessel": {"bank_size": 2},
    })


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenario=scenarios(), seed=st.integers(0, 2**31), data=st.data())
def test_metrics_stay_finite_positions_in_boxes_and_budgets_hold(scenario, seed, data):
    env = marjam.parallel_env(scenario, seed=seed)
    env.reset()
    uavs = [scenario.alice, *scenario.bobs][:len(env.possible_agents)]
    spent = {a: 0.0 for a in env.possible_agents}
    budget = scenario.constraints.p_total_mw * 1e-3
    while env.agents:
        actions = {a: np.array([data.draw(extreme) for _ in range(4)]) for a in env.agents}
        obs, rewards, _, _, infos = env.step(actions)
        info = infos["alice"]
        json.dumps(info, allow_nan=False)  # finite and serialisable
        assert np.isfinite(rewards["alice"])
        assert len(info["rate_eve"]) == len(info["secrecy_rate_per_eve"]) == scenario.n_eves
        for agent, uav in zip(env.possible_agents, uavs):
            assert np.all(np.array(info["positions"][agent]) >= uav.box.min)
            assert np.all(np.array(info["positions"][agent]) <= uav.box.max)
            spent[agent] += info["power_w"][agent]
            assert info["power_w"][agent] <= scenario.constraints.p_max_mw * 1e-3 + 1e-15
            assert 0.0 <= info["budget_left_w"][agent] <= budget
            assert spent[agent] <= budget + 1e-12
        for agent, o in obs.items():
            assert env.observation_space(agent).contains(o)
        assert env.state_space.contains(env.state())
