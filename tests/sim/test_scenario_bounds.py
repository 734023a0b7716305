"""Plausible scenarios only: every number of a scenario file has a lower and an upper bound, the
model stays finite over the whole valid range (its extremes included), and whatever lies beyond a
bound, or would exhaust memory, is refused naming the file and the key."""

import json
import math
import re
from dataclasses import fields, is_dataclass
from types import UnionType
from typing import Literal, Union, get_args, get_origin, get_type_hints

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from marjam import scenario as sc
from marjam.cli import main
from marjam.physics.vessel import HULL
from marjam.scenario import (
    Scenario,
    ScenarioError,
    load_scenario_file,
    scenario_from_dict,
)
from marjam.sim.simulator import BatchedSimulator

# --- the bounds, read from the dataclasses ----------------------------------------------------

NUMBER = (int, float)


def _number_leaves(cls, path=""):
    """(key path, field, number type) of every numeric file key, lists' items included."""
    hints = get_type_hints(cls)
    for f in fields(cls):
        if not f.metadata.get("yaml", True):
            continue
        key = f"{path}.{f.name}" if path else f.name
        yield from _leaves_of(hints[f.name], f, key)


def _leaves_of(tp, f, key):
    if is_dataclass(tp):
        yield from _number_leaves(tp, key)
        return
    if tp in NUMBER:
        yield key, f, tp
        return
    for arm in get_args(tp):
        if arm is not Ellipsis:
            yield from _leaves_of(arm, f, key)


def _range(meta):
    """(lowest, highest) a field's bounds allow, open bounds moved one float inside."""
    lo = meta["ge"] if "ge" in meta else math.nextafter(meta["gt"], math.inf)
    hi = meta["le"] if "le" in meta else math.nextafter(meta["lt"], -math.inf)
    return lo, hi


def test_every_number_of_a_scenario_file_has_a_lower_and_an_upper_bound():
    missing = sorted({key for key, f, _ in _number_leaves(Scenario)
                      if not ({"ge", "gt"} & set(f.metadata) and {"le", "lt"} & set(f.metadata))})
    assert not missing, f"numeric scenario keys without both bounds: {missing}"


def test_every_default_lies_within_its_bounds():
    assert scenario_from_dict(Scenario().to_dict()) == Scenario()


@pytest.mark.parametrize("name", sc.shipped_scenarios())
def test_every_shipped_scenario_lies_within_the_bounds(name):
    s = sc.load_scenario(name)
    assert scenario_from_dict(s.to_dict()) == s


# --- drawing valid scenarios from the declared bounds -------------------------------------------

# Kept small for speed; their largest values get explicit tests below.
CAPS = {"time.slots": 4, "observation.history": 3, "vessel.bank_size": 2}
LIST_SIZES = {"bobs": (1, 2), "eves": (1, 2)}


def _cap(key):
    return CAPS.get(re.sub(r"\[\d+\]", "", key))


def _number(draw, tp, meta, key):
    lo, hi = _range(meta)
    cap = _cap(key)
    if cap is not None:
        hi = min(hi, cap)
    extremes = st.sampled_from([lo, hi])
    if tp is int:
        return draw(st.one_of(extremes, st.integers(int(lo), int(hi))))
    return draw(st.one_of(extremes, st.floats(lo, hi)))


def _value(draw, tp, meta, key):
    """Plain data for type `tp` at `key`, every number within the field's bounds `meta`."""
    if is_dataclass(tp):
        hints = get_type_hints(tp)
        return {f.name: _value(draw, hints[f.name], f.metadata, f"{key}.{f.name}" if key else f.name)
                for f in fields(tp) if f.metadata.get("yaml", True)}
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, UnionType):
        return _value(draw, draw(st.sampled_from(args)), meta, key)
    if origin is Literal:
        return draw(st.sampled_from(args))
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            lo, hi = LIST_SIZES.get(key, (1 if meta.get("nonempty") else 0, 3))
            return [_value(draw, args[0], {} if is_dataclass(args[0]) else meta, f"{key}[{i}]")
                    for i in range(draw(st.integers(lo, hi)))]
        return [_value(draw, a, meta, f"{key}[{i}]") for i, a in enumerate(args)]
    if tp is bool:
        return draw(st.booleans())
    if tp is str:
        return draw(st.text(st.characters(codec="utf-8"), min_size=1, max_size=12))
    return _number(draw, tp, meta, key)


def _inside(draw, lo, hi):
    """A point of the box [lo, hi]: a corner's coordinate, or one in between."""
    return [draw(st.sampled_from([a, b, a + (b - a) / 2])) for a, b in zip(lo, hi)]


def _ordered(a, b):
    return [min(x, y) for x, y in zip(a, b)], [max(x, y) for x, y in zip(a, b)]


def _clip(point, lo, hi):
    return [min(max(p, a), b) for p, a, b in zip(point, lo, hi)]


def _place(draw, data):
    """Make the drawn relations between fields hold (corners ordered, starts inside their boxes,
    areas and bands, UAVs above the sea, the vessel at its surface): only cross-field checks,
    never a bound, are satisfied here; every number stays within its own bounds."""
    c = data["constraints"]
    c["p_min_mw"], c["p_max_mw"] = sorted([c["p_min_mw"], c["p_max_mw"]])
    for agent in [data["alice"], *data["bobs"]]:
        box = agent["box"]
        lo, hi = _ordered(box["min"], box["max"])
        lo[2], hi[2] = (min(max(z, 0.0), sc.MAX_ALTITUDE_M) for z in (lo[2], hi[2]))
        box["min"], box["max"] = lo, hi
        if agent["start"] != "random":
            agent["start"] = _inside(draw, lo, hi)
    for eve in data["eves"]:
        area = eve["area"]
        area["min"], area["max"] = _ordered(area["min"], area["max"])
        eve["altitude_m"] = sorted(eve["altitude_m"])
        eve["start"] = _inside(draw, [*area["min"], eve["altitude_m"][0]], [*area["max"], eve["altitude_m"][1]])
        eve["waypoints"] = [_clip(w, area["min"], area["max"]) for w in eve["waypoints"]]
        if eve["pattern"] == "waypoints" and not eve["waypoints"]:
            eve["waypoints"] = [list(area["max"])]
    vessel = data["vessel"]
    sea = vessel["sea_state"]  # no steeper than a wave can be
    wavelength = 9.81 * sea["wave_period_s"] ** 2 / (2.0 * math.pi)
    sea["wave_height_m"] = min(sea["wave_height_m"], sc.MAX_WAVE_STEEPNESS * wavelength)
    ih, ratio = vessel["inertia_h_kgm2"], sc.VESSEL_INERTIA_RATIO  # gyroscopic coupling kept in range
    lowest_iv = math.nextafter(ih / (2 * ratio), math.inf)
    vessel["inertia_v_kgm2"] = min(max(vessel["inertia_v_kgm2"], lowest_iv), ratio * ih)
    start = vessel["start"]
    if all(math.dist(start[:2], p) < HULL.acceptance_radius_m for p in vessel["route"]):  # somewhere to go
        vessel["route"].append([start[0] - math.copysign(10.0, start[0]), start[1]])
    z = sc.MAX_VESSEL_START_Z_M
    vessel["start"][2] = draw(st.one_of(st.sampled_from([-z, 0.0, z]), st.floats(-z, z)))
    return data


@st.composite
def scenario_dicts(draw):
    return _place(draw, _value(draw, Scenario, {}, ""))


def test_the_drawn_numbers_cover_every_numeric_field():
    leaves = list(_number_leaves(Scenario))
    assert len({key for key, _, _ in leaves}) > 60
    for key, f, _ in leaves:
        lo, hi = _range(f.metadata)
        assert lo < hi, key


def _finite(name, value):
    array = np.asarray(value, dtype=np.float64)
    assert np.isfinite(array).all(), f"{name} is not finite: {array}"


def _run_episode(scenario, actions):
    """Build, reset and step a 2-copy simulator through a whole episode (and its autoreset),
    checking that everything it reports is finite."""
    sim = BatchedSimulator(scenario, num_envs=2, seed=0)
    sim.reset()
    for name in ("obs", "state", "uav_pos", "eve_pos", "uav_budget"):
        _finite(name, getattr(sim, name))
    _finite("vessel", sim.vessel_row())
    for t in range(sim.slots):
        result = sim.step(actions(t, (sim.num_envs, sim.n_uavs, 4)))
        for name in ("reward", "secrecy", "secrecy_unclipped", "energy_j", "rate_mu", "rate_eve",
                     "secrecy_eve", "interference_w", "reward_terms", "uav_power", "uav_budget", "uav_pos",
                     "eve_pos", "obs", "state", "final_obs", "final_state"):
            _finite(f"slot {t + 1}: {name}", getattr(sim, name))
        _finite(f"slot {t + 1}: vessel", sim.vessel_row())
        _finite(f"slot {t + 1}: step reward", result.reward)
        for b in range(sim.num_envs):
            json.dumps(sim.info(b), allow_nan=False)  # every reported metric finite and serialisable
    return sim


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(data=scenario_dicts(), seed=st.integers(0, 2**32 - 1), extreme_actions=st.booleans())
def test_the_model_stays_finite_over_the_whole_valid_range(data, seed, extreme_actions):
    try:
        scenario = scenario_from_dict(data)
    except ScenarioError:
        assume(False)  # a cross-check (wave steepness, hull, ...) refuses this combination
    rng = np.random.default_rng(seed)

    def actions(t, shape):
        a = rng.uniform(-1.0, 1.0, shape)
        return np.sign(a) if extreme_actions else a

    _run_episode(scenario, actions)


def _random_actions(t, shape):
    return np.random.default_rng(t).uniform(-1.0, 1.0, shape)


def _largest(section, key):
    """The upper bound of `section.key`, as its field declares it."""
    meta = next(f for f in fields(get_type_hints(Scenario)[section]) if f.name == key).metadata
    return _range(meta)[1]


def test_the_largest_slot_count_builds_resets_and_steps():
    slots = _largest("time", "slots")
    s = scenario_from_dict({"time": {"slots": slots}, "vessel": {"bank_size": 1}})
    sim = BatchedSimulator(s, num_envs=2, seed=0)
    sim.reset()
    for t in range(3):
        sim.step(_random_actions(t, (2, sim.n_uavs, 4)))
    assert sim.slots == slots and sim._vessel_bank.shape == (1, slots + 1, 15)
    _finite("reward", sim.reward)
    _finite("vessel", sim._vessel_bank)  # the whole 10,000-slot trajectory


def test_the_longest_history_and_the_largest_bank_build_reset_and_step():
    history, bank = _largest("observation", "history"), _largest("vessel", "bank_size")
    s = scenario_from_dict({"time": {"slots": 2}, "observation": {"history": history},
                            "vessel": {"bank_size": bank}})
    sim = _run_episode(s, _random_actions)
    assert sim.eve_hist.shape[2] == history and sim._vessel_bank.shape[0] == bank


def test_the_most_jammers_and_eves_build_reset_and_step():
    most = sc.MAX_AGENTS
    history = sc.MAX_EVE_HISTORY_ENTRIES // most
    s = scenario_from_dict({"time": {"slots": 2}, "bobs": [{}] * most, "eves": [{}] * most,
                            "observation": {"history": history}, "vessel": {"bank_size": 1}})
    sim = _run_episode(s, _random_actions)
    assert (sim.n_uavs, sim.n_eves) == (most + 1, most)


def _tops(cls, words=("speed", "rate")):
    """The upper bound of every field of `cls` whose name holds one of `words`."""
    return {f.name: _range(f.metadata)[1] for f in fields(cls) if any(w in f.name for w in words)}


def test_the_longest_slots_at_the_highest_speeds_stay_finite():
    s = scenario_from_dict({"time": {"slots": 3, "slot_s": _largest("time", "slot_s")}, "uav": _tops(sc.UAVConfig),
                            "vessel": {"bank_size": 1, **_tops(sc.VesselConfig), "sea_state": _tops(sc.SeaState)},
                            "eves": [{"pattern": "random_walk", **_tops(sc.EveConfig)}]})
    assert (s.vessel.surge_speed_mps, s.vessel.sea_state.wind_speed_mps, s.eves[0].speed_mps) == (10, 40, 100)
    _run_episode(s, lambda t, shape: np.ones(shape))


# --- refusals ----------------------------------------------------------------------------------

OVER = [
    ("time: {slot_s: 1e308}\n", "time.slot_s", "must be <= 60"),
    ("time: {slot_s: 60.001}\n", "time.slot_s", "must be <= 60"),
    ("time: {slots: 1e9}\n", "time.slots", "must be <= 10,000"),
    ("time: {slots: 10001}\n", "time.slots", "must be <= 10,000"),
    ("observation: {history: 1e7}\n", "observation.history", "must be <= 1,000"),
    ("observation: {history: 1001}\n", "observation.history", "must be <= 1,000"),
    ("vessel: {surge_speed_mps: 100}\n", "vessel.surge_speed_mps", "must be <= 10"),
    ("vessel: {bank_size: 4097}\n", "vessel.bank_size", "must be <= 4,096"),
    ("vessel: {max_yaw_rate_rps: 2.5}\n", "vessel.max_yaw_rate_rps", "must be <= 2"),
    ("vessel: {mass_kg: 1e6}\n", "vessel.mass_kg", "must be <= 1,000"),
    ("vessel: {mass_kg: 10}\n", "vessel.mass_kg", "must be >= 50"),
    ("vessel: {inertia_h_kgm2: 20, inertia_v_kgm2: 5000}\n", "vessel.inertia_v_kgm2", "gyroscopic"),
    ("vessel: {mass_kg: 1000, inertia_h_kgm2: 20}\n", "vessel.inertia_h_kgm2", "natural period"),
    ("vessel: {start: [150, 300, 30]}\n", "vessel.start[2]", "the vessel floats"),
    ("vessel: {route: [[150, 300], [1e6, 300]]}\n", "vessel.route[1][0]", "must be <= 100,000"),
    ("vessel: {sea_state: {wind_speed_mps: 1000}}\n", "vessel.sea_state.wind_speed_mps", "must be <= 40"),
    ("vessel: {sea_state: {current_speed_mps: 6}}\n", "vessel.sea_state.current_speed_mps", "must be <= 5"),
    ("vessel: {sea_state: {wave_height_m: 10, wave_period_s: 3}}\n", "vessel.sea_state.wave_height_m",
     "steeper than a wave can be"),
    ("vessel: {sea_state: {wave_period_s: 0.5}}\n", "vessel.sea_state.wave_period_s", "must be >= 1"),
    ("uav: {max_speed_h_mps: 1e5}\n", "uav.max_speed_h_mps", "must be <= 100"),
    ("uav: {max_speed_v_mps: 51}\n", "uav.max_speed_v_mps", "must be <= 50"),
    ("uav: {mass_kg: 501}\n", "uav.mass_kg", "must be <= 500"),
    ("uav: {propulsion: {tip_speed_mps: 1e-300}}\n", "uav.propulsion.tip_speed_mps", "must be >= 10"),
    ("uav: {propulsion: {induced_velocity_mps: 0.01}}\n", "uav.propulsion.induced_velocity_mps", ">= 0.5"),
    ("eves:\n  - {speed_mps: 101}\n", "eves[0].speed_mps", "must be <= 100"),
    ("eves:\n  - {speed_std_mps: 51}\n", "eves[0].speed_std_mps", "must be <= 50"),
    ("eves:\n  - {altitude_m: [50, 20000]}\n", "eves[0].altitude_m[1]", "must be <= 10,000"),
    ("eves:\n  - {pattern: random_walk, heading_rad: 100}\n", "eves[0].heading_rad", "must be <= 6.28"),
    ("eves:\n  - {area: {min: [-2e5, 0]}}\n", "eves[0].area.min[0]", "must be >= -100,000"),
    ("alice: {box: {min: [100, 100, -50]}}\n", "alice.box.min[2]", "altitude must be within"),
    ("bobs:\n  - {box: {min: [0, 0, 0], max: [1e9, 10, 10]}}\n", "bobs[0].box.max[0]", "must be <= 100,000"),
    ("constraints: {p_max_mw: 10001}\n", "constraints.p_max_mw", "must be <= 10,000"),
    ("constraints: {p_total_mw: 1e9}\n", "constraints.p_total_mw", "must be <= 100,000,000"),
    ("constraints: {interference_max_dbm: -4000}\n", "constraints.interference_max_dbm", "must be >= -200"),
    ("constraints: {r_min: 1000}\n", "constraints.r_min", "must be <= 100"),
    ("channel: {noise_dbm: -1000}\n", "channel.noise_dbm", "must be >= -200"),
    ("channel: {antenna_gain_dbi: 100}\n", "channel.antenna_gain_dbi", "must be <= 60"),
    ("channel: {carrier_hz: 1e-300}\n", "channel.carrier_hz", "must be >= 100,000,000"),
    ("channel: {carrier_hz: 1e12}\n", "channel.carrier_hz", "must be <= 100,000,000,000"),
    ("channel: {u2v: {rician_k: 1e7}}\n", "channel.u2v.rician_k", "must be <= 1,000,000"),
    ("channel: {u2v: {ref_distance_m: 0.5}}\n", "channel.u2v.ref_distance_m", "must be >= 1"),
    ("channel: {u2v: {offset_db: 1000}}\n", "channel.u2v.offset_db", "must be <= 300"),
    ("channel: {u2v: {exponent_index: 11}}\n", "channel.u2v.exponent_index", "must be <= 10"),
    ("reward: {mu_energy: 1e7}\n", "reward.mu_energy", "must be <= 1,000,000"),
    ("reward: {w_secrecy: 101}\n", "reward.w_secrecy", "must be <= 100"),
    ("seed: 4294967296\n", "seed", "must be <="),
    ("name: " + "x" * 201 + "\n", "name", "longer than 200 characters"),
    ("bobs: [" + ", ".join(["{}"] * 65) + "]\n", "bobs", "more than 64 jammers"),
    ("eves: [" + ", ".join(["{}"] * 65) + "]\n", "eves", "more than 64 Eves"),
    ("eves: [{}, {}, {}, {}, {}]\nobservation: {history: 1000}\n", "observation.history", "history entries"),
    ("time: {slots: 10000}\nvessel: {bank_size: 4096}\n", "vessel.bank_size", "GiB"),
    ("time: {slots: 10000, slot_s: 60}\nvessel: {bank_size: 100}\n", "vessel.bank_size", "RK4 sub-steps"),
]


def _write(tmp_path, text, name="over.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(("text", "key", "reason"), OVER, ids=[f"{c[1]}-{i}" for i, c in enumerate(OVER)])
def test_a_value_beyond_its_bound_is_refused_naming_file_and_key(tmp_path, text, key, reason):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert reason in message
    assert len(message) < 400


CLI_OVER = [c for c in OVER if c[1] in {"time.slot_s", "time.slots", "observation.history", "vessel.surge_speed_mps",
                                        "vessel.bank_size", "channel.carrier_hz", "bobs", "eves[0].speed_mps"}]


@pytest.mark.parametrize(("text", "key", "reason"), CLI_OVER, ids=[f"{c[1]}-{i}" for i, c in enumerate(CLI_OVER)])
def test_marjam_check_refuses_a_value_beyond_its_bound_with_exit_2(tmp_path, capsys, text, key, reason):
    path = _write(tmp_path, text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {key}: " in err and reason in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_slots_1e9_is_refused_though_it_is_an_integral_float():
    with pytest.raises(ScenarioError, match=r"^<dict>: time\.slots: 1000000000\.0: must be <= 10,000"):
        scenario_from_dict({"time": {"slots": 1e9}})
    with pytest.raises(ScenarioError, match=r"time\.slots: .*: expected an integer"):
        scenario_from_dict({"time": {"slots": 1e9 + 0.5}})


def test_the_bounds_themselves_are_accepted():
    s = scenario_from_dict({"time": {"slots": 10_000, "slot_s": 60}, "observation": {"history": 1000},
                            "vessel": {"surge_speed_mps": 10, "bank_size": 0},
                            "constraints": {"p_max_mw": 10_000, "p_total_mw": 1e8}})
    assert (s.time.slots, s.time.slot_s, s.observation.history, s.vessel.surge_speed_mps) == (10_000, 60.0, 1000, 10.0)
    assert scenario_from_dict({"vessel": {"bank_size": 4096}}).vessel.bank_size == 4096


def test_the_bank_memory_cap_is_one_gibibyte():
    rows = sc.MAX_VESSEL_BANK_BYTES // (15 * 8)
    largest_fit = rows // 4096 - 1  # slots + 1 rows per trajectory
    assert scenario_from_dict({"time": {"slots": largest_fit}, "vessel": {"bank_size": 4096}})
    with pytest.raises(ScenarioError, match="vessel.bank_size: 4096: .* GiB"):
        scenario_from_dict({"time": {"slots": largest_fit + 1}, "vessel": {"bank_size": 4096}})


# --- alias bombs -------------------------------------------------------------------------------


def _laughs(leaf, levels=9, width=9):
    """The "billion laughs": `levels` nested anchors, each `width` aliases of the one before
    (9 ** 9 leaves once expanded), as one YAML flow sequence."""
    items = [f"&a0 [{', '.join([leaf] * width)}]"]
    items += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "[" + ", ".join(items) + "]"


BOMBS = [
    ("name: {}\n", '"lol"', "name"),
    ("vessel: {{route: {}}}\n", "1", "vessel.route[0]"),
    ("eves: [{{pattern: waypoints, waypoints: {}}}]\n", "1", "eves[0].waypoints[0]"),
    ("alice: {{box: {{min: {}}}}}\n", "1", "alice.box.min"),
    ("bobs: {}\n", '"lol"', "bobs[0]"),
    ("time: {{slots: {}}}\n", "1", "time.slots"),
    ("lol: {}\n", '"lol"', "lol"),
]


@pytest.mark.parametrize(("template", "leaf", "key"), BOMBS, ids=[b[2] for b in BOMBS])
def test_a_yaml_alias_bomb_is_refused_with_a_short_message_naming_the_key(tmp_path, capsys, template, leaf, key):
    path = _write(tmp_path, template.format(_laughs(leaf)), "bomb.yaml")
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: ") and len(message) < 400, message
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {key}: " in err and len(err) < 400

