"""Scenario files (docs/MODEL.md, "Scenario files"): defaults, shipped files, validation messages."""

import dataclasses
from pathlib import Path

import pytest

from marjam.scenario import (
    EVE_PATTERNS,
    SHIPPED_DIR,
    Box,
    EveConfig,
    Scenario,
    ScenarioError,
    UAVAgentConfig,
    describe,
    load_scenario,
    load_scenario_file,
    scenario_from_dict,
    shipped_scenarios,
)

SHIPPED = ["approach", "budget", "extended", "extended_10x10", "extended_5x5", "random_walk", "retreat"]


def write(tmp_path: Path, text: str, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --- defaults ----------------------------------------------------------------


def test_defaults_are_the_spec_values():
    s = Scenario()
    assert (s.name, s.seed, s.jamming) == ("custom", 0, True)
    assert (s.time.slots, s.time.slot_s) == (100, 1.0)
    assert (s.channel.carrier_hz, s.channel.noise_dbm, s.channel.antenna_gain_dbi) == (2.4e9, -107.0, 8.0)
    u2v = s.channel.u2v
    assert (u2v.ref_distance_m, u2v.exponent_index, u2v.offset_db) == (2600.0, 1.5, 116.7)
    assert (u2v.shadowing_std_db, u2v.rician_k, u2v.small_scale_fading) == (2.0, 31.3, True)
    c = s.constraints
    assert (c.p_min_mw, c.p_max_mw, c.p_total_mw) == (0.0, 4.0, 400.0)
    assert (c.r_min, c.interference_max_dbm, c.eve_min_distance_to_alice_m) == (0.0014, -74.0, 30.0)
    r = s.reward
    assert (r.w_secrecy, r.w_energy, r.mu_secrecy, r.mu_energy) == (0.6, 0.4, 1.0, 1.0e-3)
    assert (r.mu_rate_penalty, r.mu_interference_penalty) == (10.0, 1.0)
    assert (s.uav.mass_kg, s.uav.max_speed_h_mps, s.uav.max_speed_v_mps) == (2.0, 20.0, 5.0)
    p = s.uav.propulsion
    assert (p.blade_profile_w, p.induced_w, p.tip_speed_mps, p.induced_velocity_mps) == (79.86, 88.63, 120.0, 4.03)
    assert (p.fuselage_drag_ratio, p.air_density_kgpm3, p.rotor_solidity, p.rotor_area_m2) == (0.6, 1.225, 0.05, 0.503)
    assert s.alice == UAVAgentConfig(Box((100.0, 100.0, 50.0), (200.0, 200.0, 70.0)), "random")
    assert s.bobs == (UAVAgentConfig(Box((200.0, 400.0, 50.0), (300.0, 500.0, 70.0)), "random"),)
    v = s.vessel
    assert (v.start, v.route) == ((150.0, 300.0, 0.0), ((150.0, 300.0), (250.0, 300.0)))
    assert (v.surge_speed_mps, v.max_yaw_rate_rps, v.mass_kg, v.inertia_h_kgm2, v.inertia_v_kgm2) == (
        1.0, 0.5, 100.0, 300.0, 150.0,
    )
    assert s.eves == (EveConfig(),)
    e = s.eves[0]
    assert (e.pattern, e.start, e.speed_mps, e.altitude_m) == ("approach", (240.0, 440.0, 60.0), 1.5, (50.0, 70.0))
    assert (e.area.min, e.area.max) == ((0.0, 0.0), (500.0, 600.0))
    o = s.observation
    assert (o.eve_detect_prob, o.eve_position_noise_m, o.history) == (0.8, 1.0, 10)
    assert (s.n_jammers, s.n_eves) == (1, 1)


def test_an_empty_mapping_is_the_default_scenario():
    assert scenario_from_dict({}) == Scenario()


def test_eve_patterns_are_the_five_of_the_spec():
    assert EVE_PATTERNS == ("approach", "retreat", "random_walk", "static", "waypoints")


def test_jamming_off_means_no_jammers_take_part():
    s = scenario_from_dict({"jamming": False})
    assert (s.n_jammers, len(s.bobs)) == (0, 1)


# --- shipped scenarios ---------------------------------------------------------


def test_shipped_scenarios_are_listed_sorted():
    assert shipped_scenarios() == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenario_loads_by_name_with_or_without_suffix_and_by_path(name):
    by_name = load_scenario(name)
    assert by_name.name == name
    assert load_scenario(f"{name}.yaml") == by_name
    path = SHIPPED_DIR / f"{name}.yaml"
    assert load_scenario(path) == by_name
    assert load_scenario_file(str(path)).source == str(path)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_files_set_their_name(name):
    text = (SHIPPED_DIR / f"{name}.yaml").read_text()
    assert f"\nname: {name}\n" in text


def test_approach_is_the_spec_example_which_is_all_defaults():
    assert load_scenario("approach") == dataclasses.replace(Scenario(), name="approach")


@pytest.mark.parametrize("pattern", ["retreat", "random_walk"])
def test_retreat_and_random_walk_differ_from_approach_only_in_the_eve_pattern(pattern):
    expected = dataclasses.replace(Scenario(), name=pattern, eves=(EveConfig(pattern=pattern),))
    assert load_scenario(pattern) == expected


@pytest.mark.parametrize("n", [5, 10])
def test_the_large_extended_scenarios_grow_extended_jammer_by_eve(n):
    s, small = load_scenario(f"extended_{n}x{n}"), load_scenario("extended")
    assert (s.n_jammers, s.n_eves) == (n, n)
    assert s.bobs[:3] == small.bobs and s.eves[:3] == small.eves  # extended's first three, then more
    assert [e.pattern for e in s.eves] == [("approach", "retreat", "random_walk")[i % 3] for i in range(n)]
    assert len({b.box for b in s.bobs}) == n and len({e.start for e in s.eves}) == n
    assert (s.alice, s.vessel) == (small.alice, small.vessel)
    for bob, eve in zip(s.bobs, s.eves):  # each jammer guards the area its Eve starts in
        assert all(lo <= x <= hi for x, lo, hi in zip(eve.start, bob.box.min, bob.box.max))


def test_extended_has_three_jammers_against_three_eves_of_mixed_patterns():
    s = load_scenario("extended")
    assert (s.n_jammers, s.n_eves) == (3, 3)
    assert [e.pattern for e in s.eves] == ["approach", "retreat", "random_walk"]
    assert len({b.box for b in s.bobs}) == 3
    assert s.alice == Scenario().alice
    assert s.vessel == Scenario().vessel
    for bob, eve in zip(s.bobs, s.eves):
        assert all(lo <= x <= hi for x, lo, hi in zip(eve.start, bob.box.min, bob.box.max))


# --- round trip, replacement, numbers ----------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_to_dict_round_trips(name):
    s = load_scenario(name)
    d = s.to_dict()
    assert "source" not in d
    assert isinstance(d["bobs"], list) and isinstance(d["vessel"]["route"][0], list)
    assert scenario_from_dict(d) == s


def test_a_given_list_replaces_the_default_and_its_items_fill_from_item_defaults():
    s = scenario_from_dict({"bobs": [{"start": [250, 450, 60]}, {}], "eves": [{"pattern": "static"}]})
    jammer_box = Box((200.0, 400.0, 50.0), (300.0, 500.0, 70.0))
    assert s.bobs == (UAVAgentConfig(jammer_box, (250.0, 450.0, 60.0)), UAVAgentConfig(jammer_box, "random"))
    assert s.eves == (EveConfig(pattern="static"),)


def test_a_partly_given_mapping_keeps_the_other_defaults():
    s = scenario_from_dict({"alice": {"box": {"max": [200, 200, 80]}}, "channel": {"u2v": {"rician_k": 0}}})
    assert s.alice.box == Box((100.0, 100.0, 50.0), (200.0, 200.0, 80.0))
    assert s.channel.u2v.rician_k == 0.0 and s.channel.u2v.offset_db == 116.7


def test_exponent_numbers_parse_as_floats(tmp_path):
    s = load_scenario_file(write(tmp_path, "channel: {carrier_hz: 2.4e9}\nreward: {mu_energy: 1.0e-3}\n", "ok.yaml"))
    assert s.channel.carrier_hz == 2.4e9 and isinstance(s.channel.carrier_hz, float)
    assert s.reward.mu_energy == 0.001 and isinstance(s.reward.mu_energy, float)


def test_integers_are_accepted_where_floats_are_expected_and_integral_floats_where_ints_are():
    s = scenario_from_dict({"time": {"slots": 50.0, "slot_s": 2}})
    assert (s.time.slots, s.time.slot_s) == (50, 2.0)
    assert isinstance(s.time.slots, int) and isinstance(s.time.slot_s, float)


def test_an_empty_file_is_the_default_scenario(tmp_path):
    path = write(tmp_path, "# nothing differs\n", "empty.yaml")
    assert load_scenario(path) == Scenario()


def test_a_mapping_and_a_scenario_are_accepted_by_load_scenario():
    s = Scenario(name="x")
    assert load_scenario(s) is s
    assert load_scenario({"name": "x"}) == s


# --- weights -------------------------------------------------------------------


def test_with_weights_replaces_only_the_two_weights():
    s = load_scenario("approach").with_weights(0.8, 0.2)
    assert (s.reward.w_secrecy, s.reward.w_energy, s.reward.mu_energy) == (0.8, 0.2, 1.0e-3)
    assert s.name == "approach"


@pytest.mark.parametrize("weights", [(-0.1, 0.5), (0.5, float("nan")), (float("inf"), 0.1)])
def test_with_weights_refuses_negative_or_non_finite(weights):
    with pytest.raises(ScenarioError, match="reward.w_"):
        Scenario().with_weights(*weights)


# --- refusals ------------------------------------------------------------------

INVALID = [
    ("bobs:\n  - box: {min: [300, 400, 50], max: [200, 500, 70]}\n", "bobs[0].box.min", "on axis x"),
    ("alice: {start: [0, 0, 0]}\n", "alice.start", "outside its box"),
    ("eves:\n  - {}\n  - {altitude_m: [70, 50]}\n", "eves[1].altitude_m", "lo > hi"),
    ("eves:\n  - {start: [240, 440, 90]}\n", "eves[0].start", "altitude"),
    ("eves:\n  - {start: [600, 440, 60]}\n", "eves[0].start", "outside its area"),
    ("eves:\n  - {pattern: circle}\n", "eves[0].pattern", "'random_walk'"),
    ("eves:\n  - {pattern: waypoints}\n", "eves[0].waypoints", "at least one waypoint"),
    ("eves:\n  - {memory: 1.0}\n", "eves[0].memory", "must be < 1"),
    ("eves:\n  - {area: {min: [0, 700], max: [500, 600]}}\n", "eves[0].area.min", "on axis y"),
    ("constraints: {p_min_mw: 10, p_max_mw: 5}\n", "constraints.p_max_mw", "below p_min_mw"),
    ("constraints: {p_total_mw: -1}\n", "constraints.p_total_mw", ">= 0"),
    ("time: {slots: 0}\n", "time.slots", ">= 1"),
    ("vessel: {route: [[151, 301]]}\n", "vessel.route", "needs a waypoint"),
    ("time: {slots: 10.5}\n", "time.slots", "integer"),
    ("time: {slot_s: 0}\n", "time.slot_s", "> 0"),
    ("time: {slot_s: '1.0'}\n", "time.slot_s", "expected a number, got a string"),
    ("time: {slot_s: .inf}\n", "time.slot_s", "finite"),
    ("seed: true\n", "seed", "expected an integer, got a boolean"),
    ("jamming: yes\n", "jamming", "true or false"),
    ("channel: {u2v: {rician_k: -1}}\n", "channel.u2v.rician_k", ">= 0"),
    ("channel: {u2v: {shadowing_std_db: -2}}\n", "channel.u2v.shadowing_std_db", ">= 0"),
    ("channel: {carrier_hz: 0}\n", "channel.carrier_hz", ">= 100,000,000"),
    ("channel: {u2v: {fading: false}}\n", "channel.u2v.fading", "allowed keys"),
    ("observation: {eve_detect_prob: 1.5}\n", "observation.eve_detect_prob", "<= 1"),
    ("observation: {history: 0}\n", "observation.history", ">= 1"),
    ("vessel: {bank_size: -1}\n", "vessel.bank_size", ">= 0"),
    ("vessel: {route: []}\n", "vessel.route", "must not be empty"),
    ("vessel: {route: [[1, 2], [3]]}\n", "vessel.route[1]", "2 numbers"),
    ("vessel: {start: [1, 2]}\n", "vessel.start", "3 numbers"),
    ("vessel: {mass_kg: -5}\n", "vessel.mass_kg", ">= 50"),
    ("uav: {max_speed_h_mps: -1}\n", "uav.max_speed_h_mps", ">= 0"),
    ("bobs: []\n", "bobs", "must not be empty"),
    ("eves: []\n", "eves", "must not be empty"),
    ("bobs:\n  - {start: randomly}\n", "bobs[0].start", "'random'"),
    ("bobs: {box: {}}\n", "bobs", "expected a list of mappings"),
    ("time: 100\n", "time", "expected a mapping"),
    ("reward: {w_secrecy: -0.5}\n", "reward.w_secrecy", ">= 0"),
    ("colour: red\n", "colour", "allowed keys"),
    ("source: here\n", "source", "unknown key"),
]


@pytest.mark.parametrize(("text", "key_path", "reason"), INVALID, ids=[case[1] for case in INVALID])
def test_an_invalid_file_is_refused_naming_file_key_path_and_reason(tmp_path, text, key_path, reason):
    path = write(tmp_path, text, "scenario_under_test.yaml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key_path}: ")
    assert reason in message


def test_the_offending_value_is_in_the_message(tmp_path):
    path = write(tmp_path, "time: {slots: -3}\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: time\.slots: -3: must be >= 1"):
        load_scenario_file(path)


def test_an_unknown_key_error_lists_the_allowed_keys(tmp_path):
    path = write(tmp_path, "time: {slot: 1}\n")
    with pytest.raises(ScenarioError, match="allowed keys: slot_s, slots"):
        load_scenario_file(path)


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    path = write(tmp_path, "name: x\ntime: {slots: 10\nseed: 1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    assert str(info.value).startswith(f"{path}: line ")
    assert "not valid YAML" in str(info.value)


def test_a_syntax_error_line_is_the_offending_line(tmp_path):
    path = write(tmp_path, "name: x\nseed: 1\nbad: a: b\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: line 3, column \d+: not valid YAML"):
        load_scenario_file(path)


def test_a_duplicate_key_is_refused_with_its_line(tmp_path):
    path = write(tmp_path, "seed: 1\nseed: 2\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: line 2"):
        load_scenario_file(path)


def test_a_non_mapping_top_level_is_refused(tmp_path):
    path = write(tmp_path, "- name: x\n- seed: 1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario_file(path)
    assert str(info.value).startswith(f"{path}: (top level): ")
    assert "expected a mapping" in str(info.value)


def test_a_dict_error_names_dict_as_the_file():
    with pytest.raises(ScenarioError, match=r"^<dict>: bobs\[0\]\.box\.min: "):
        scenario_from_dict({"bobs": [{"box": {"min": [0, 0, 100]}}]})


def test_an_unknown_shipped_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError) as info:
        load_scenario("no_such_scenario")
    message = str(info.value)
    assert message.startswith("no_such_scenario: ")
    assert "approach, budget, extended, extended_10x10, extended_5x5, random_walk, retreat" in message


def test_an_unreadable_path_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario_file(tmp_path / "missing.yaml")


# --- summary -------------------------------------------------------------------


def test_describe_gives_the_main_facts_with_units():
    text = describe(load_scenario("extended"))
    for fact in ["extended", "100 slots x 1 s", "J = 3", "M = 3", "jamming on", "0-4 mW per slot", "400 mW",
                 "x 100-200 m", "approach", "retreat", "random_walk", "w_secrecy 0.6", "w_energy 0.4", "seed 0"]:
        assert fact in text
    assert "jamming off" in describe(scenario_from_dict({"jamming": False}))
