"""The vessel model (docs/MODEL.md, "The vessel"): route following, wave response, limits, seeding, output layout."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from marjam.physics.vessel import (
    ETA_DOWN,
    ETA_ROLL,
    HULL,
    ROW_ATTITUDE,
    ROW_BODY_VELOCITY,
    ROW_POSITION,
    ROW_SIZE,
    ROW_WORLD_VELOCITY,
    VESSEL_COLUMNS,
    Disturbances,
    Patrol,
    TimeGrid,
    bank_rng,
    hull_model,
    integrate_ned,
    natural_periods_s,
    simulate_vessel,
    start_state,
    vessel_bank,
)

COL = {name: i for i, name in enumerate(VESSEL_COLUMNS)}
SQUARE = ((150.0, 300.0), (190.0, 300.0), (190.0, 340.0), (150.0, 340.0))


def sea(wind=5.0, current=0.3, height=0.5, period=6.0):
    return SimpleNamespace(wind_speed_mps=wind, current_speed_mps=current, wave_height_m=height,
                           wave_period_s=period)


CALM = sea(0.0, 0.0, 0.0, 0.0)


def vessel(sea_state=None, route=((150.0, 300.0), (250.0, 300.0)), start=(150.0, 300.0, 0.0), **kw):
    """A stand-in for scenario.VesselConfig with its defaults."""
    base = dict(start=start, route=route, surge_speed_mps=1.0, max_yaw_rate_rps=0.5, mass_kg=100.0,
                inertia_h_kgm2=300.0, inertia_v_kgm2=150.0, sea_state=sea() if sea_state is None else sea_state,
                bank_size=128)
    base.update(kw)
    return SimpleNamespace(**base)


def run(v, slots=100, slot_s=1.0, seed=0):
    return simulate_vessel(v, slots, slot_s, np.random.default_rng(seed))


def col(traj, name):
    return traj[..., COL[name]]


def test_calm_sea_moves_exactly_along_the_route_at_the_target_speed():
    traj = run(vessel(CALM))
    straight = traj[:96]  # the waypoint (250, 300) is reached at ~97 s, then the patrol turns back
    n = np.arange(96)
    np.testing.assert_allclose(col(straight, "x_m"), 150.0 + n, atol=0.1)
    np.testing.assert_allclose(col(straight, "y_m"), 300.0, atol=1e-9)
    np.testing.assert_allclose(col(straight, "u_mps"), 1.0, atol=1e-3)
    np.testing.assert_allclose(col(straight, "vx_mps"), 1.0, atol=1e-3)
    np.testing.assert_allclose(col(straight, "yaw_rad"), 0.0, atol=1e-12)  # heading east
    for name in ("z_m", "roll_rad", "pitch_rad", "w_mps", "p_rps", "q_rps", "vz_mps"):
        assert np.abs(col(straight, name)).max() == 0.0, name  # no heave, roll or pitch at all
        # In the turn only the still-air drag on the sway velocity heels the boat, by ~1e-5 rad.
        assert np.abs(col(traj, name)).max() < 1e-4, name
    path = np.hypot(np.diff(col(traj, "x_m")), np.diff(col(traj, "y_m"))).sum()
    assert path == pytest.approx(100.0, abs=0.5)
    assert 246.0 < col(traj, "x_m")[-1] < 251.0


def test_world_yaw_is_counter_clockwise_from_east_and_wrapped_to_minus_pi_pi():
    north = run(vessel(CALM, route=((150.0, 400.0),)), slots=10)
    assert col(north, "yaw_rad")[5] == pytest.approx(math.pi / 2, abs=1e-9)
    assert col(north, "vy_mps")[5] == pytest.approx(1.0, abs=1e-3)
    west = run(vessel(CALM, route=((50.0, 300.0),)), slots=10)
    assert col(west, "yaw_rad")[5] == pytest.approx(math.pi, abs=1e-9)
    assert col(west, "vx_mps")[5] == pytest.approx(-1.0, abs=1e-3)


def test_default_hull_has_small_boat_natural_periods():
    periods = natural_periods_s(100.0, 300.0)
    assert 4.0 <= periods["roll"] <= 6.0
    assert 1.0 <= periods["heave"] <= 2.0
    assert periods["pitch"] < periods["roll"]


def _free_decay(index, offset, seconds=20.0, dt=0.05):
    """Integrate the calm, stopped boat from a displaced roll or down state; return that coordinate."""
    model = hull_model(100.0, 300.0, 150.0, HULL)
    state0, route_ne, wp0 = start_state((0.0, 0.0, 0.0), ((0.0, 500.0),), 0.0)
    state0[index] = offset
    steps = int(seconds / dt)
    zeros = np.zeros(HULL.wave_components)
    calm = Disturbances(wave_amplitude_m=zeros, wave_omega_rps=np.ones(HULL.wave_components), wave_number_pm=zeros,
                        wave_direction_rad=zeros, wave_phase_rad=zeros, wind_direction_rad=0.0,
                        wind_speed_mps=np.zeros(steps), current_ne_mps=(0.0, 0.0))
    states = integrate_ned(state0, Patrol(route_ne, wp0, 0.0, 0.5), model, TimeGrid(steps, 1, dt), calm)
    return states[:, index], dt


def _period_from_upward_crossings(signal, dt):
    up = np.flatnonzero((signal[:-1] < 0.0) & (signal[1:] >= 0.0))
    frac = -signal[up] / (signal[up + 1] - signal[up])
    times = (up + frac) * dt
    return np.diff(times).mean()


def test_free_roll_and_heave_decay_at_their_natural_periods():
    roll, dt = _free_decay(ETA_ROLL, 0.1)
    assert _period_from_upward_crossings(roll, dt) == pytest.approx(natural_periods_s(100.0, 300.0)["roll"], rel=0.03)
    assert abs(roll[-1]) < 0.5 * 0.1  # damped
    down, dt = _free_decay(ETA_DOWN, -0.1, seconds=4.0, dt=0.01)
    # Heave is ~0.3 of critical: its damped period is ~5 % longer than the undamped one.
    assert _period_from_upward_crossings(down, dt) == pytest.approx(natural_periods_s(100.0, 300.0)["heave"], rel=0.1)


def test_waves_make_the_boat_roll_pitch_and_heave():
    calm = run(vessel(sea(height=0.0)), slots=90)
    rough = run(vessel(sea(height=1.0)), slots=90)
    # Heave period (1.25 s) << wave period (6 s): the boat rides the surface, std(z) ~ H_s / 4.
    assert 0.6 * 0.25 < col(rough, "z_m").std() < 1.4 * 0.25
    assert col(rough, "roll_rad").std() > 0.01
    assert col(rough, "pitch_rad").std() > 0.002
    for name in ("z_m", "roll_rad", "pitch_rad"):
        assert col(rough, name).std() > 20.0 * col(calm, name).std(), name


def test_motion_grows_with_wave_height():
    low = run(vessel(sea(height=0.5)), slots=90, seed=3)
    high = run(vessel(sea(height=1.5)), slots=90, seed=3)  # same seed: same phases and directions
    assert col(high, "z_m").std() / col(low, "z_m").std() == pytest.approx(3.0, rel=0.15)
    for name in ("roll_rad", "pitch_rad"):
        assert col(high, name).std() > 2.0 * col(low, name).std(), name


@pytest.mark.parametrize("sea_state", [CALM, sea()], ids=["calm", "default-sea"])
def test_square_patrol_keeps_the_yaw_rate_limit_and_reaches_every_waypoint_in_order(sea_state):
    traj = run(vessel(sea_state, route=SQUARE), slots=440, slot_s=0.5)  # 220 s, a lap is ~160 m
    rate = np.abs(col(traj, "r_rps"))
    assert rate.max() <= 0.5 * 1.05  # only the Munk and wind yaw moments push it past the command
    assert rate.max() > 0.45  # the 90-degree corners do need the full rate
    xy = traj[:, [COL["x_m"], COL["y_m"]]]
    first_visit = []
    for wp in SQUARE[1:] + SQUARE[:1]:  # the last target is the start again: the patrol loops
        near = np.flatnonzero(np.hypot(*(xy[20:] - wp).T) < HULL.acceptance_radius_m + 0.5)
        assert near.size > 0, wp
        first_visit.append(near[0])
    assert first_visit == sorted(first_visit)


def test_same_seed_same_trajectory_and_different_seeds_differ():
    v = vessel(sea(height=1.0))
    np.testing.assert_array_equal(run(v, seed=11), run(v, seed=11))
    assert np.abs(run(v, seed=11) - run(v, seed=12)).max() > 0.05


def test_bank_rows_are_simulate_vessel_with_the_spawned_generators():
    v = vessel()
    bank = vessel_bank(v, 30, 1.0, 4, seed=5)
    again = vessel_bank(v, 30, 1.0, 4, seed=5)
    np.testing.assert_array_equal(bank, again)
    children = np.random.SeedSequence(5).spawn(4)
    for k in range(4):
        np.testing.assert_array_equal(bank[k], simulate_vessel(v, 30, 1.0, bank_rng(5, k)))
        np.testing.assert_array_equal(bank[k], simulate_vessel(v, 30, 1.0, np.random.default_rng(children[k])))
    assert np.abs(bank[0] - bank[1]).max() > 0.01


def test_output_layout_finite_float64_starting_level_at_the_start():
    v = vessel(sea(wind=10.0, current=0.5, height=2.0, period=5.0))
    traj = run(v, slots=50, slot_s=0.7)
    assert len(VESSEL_COLUMNS) == 15
    assert traj.shape == (51, 15) and traj.dtype == np.float64
    assert np.isfinite(traj).all()
    np.testing.assert_array_equal(traj[0, :3], [150.0, 300.0, 0.0])
    np.testing.assert_array_equal(traj[0, 3:5], 0.0)
    assert traj[0, COL["u_mps"]] == 1.0
    np.testing.assert_array_equal(traj[0, 7:12], 0.0)
    assert np.all((col(traj, "yaw_rad") > -math.pi) & (col(traj, "yaw_rad") <= math.pi))
    bank = vessel_bank(v, 50, 0.7, 3, seed=0)
    assert bank.shape == (3, 51, 15) and bank.dtype == np.float64 and np.isfinite(bank).all()


def test_the_row_offsets_name_the_columns():
    assert len(VESSEL_COLUMNS) == ROW_SIZE
    assert VESSEL_COLUMNS[ROW_POSITION:ROW_POSITION + 3] == ("x_m", "y_m", "z_m")
    assert VESSEL_COLUMNS[ROW_ATTITUDE:ROW_ATTITUDE + 3] == ("roll_rad", "pitch_rad", "yaw_rad")
    assert VESSEL_COLUMNS[ROW_BODY_VELOCITY:ROW_BODY_VELOCITY + 6] == (
        "u_mps", "v_mps", "w_mps", "p_rps", "q_rps", "r_rps")
    assert VESSEL_COLUMNS[ROW_WORLD_VELOCITY:ROW_WORLD_VELOCITY + 3] == ("vx_mps", "vy_mps", "vz_mps")


def test_route_without_a_far_waypoint_is_rejected():
    with pytest.raises(ValueError, match="waypoint"):
        run(vessel(CALM, route=((150.0, 300.0), (151.0, 301.0))), slots=5)
