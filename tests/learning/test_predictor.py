"""The Eve predictor (paper V-C): the LSTM, its fitting, its baselines and the state-shrinking transform
(its PettingZoo wrapper and the recorded estimates: test_predictor_transform.py)."""

import dataclasses as dc
import io

import numpy as np
import pytest
import torch

from marjam.learning.predictor import (
    EveEstimateTransform,
    EvePredictor,
    collect_histories,
    fine_tune,
    kalman_estimate,
    last_observed_estimate,
    train_predictor,
)
from marjam.scenario import load_scenario
from marjam.sim.layout import observation_layout, state_layout, world_bounds
from marjam.sim.simulator import BatchedSimulator


def gappy_crossing():
    """An Eve crossing the area at 3 m/s from (100, 550) towards a far waypoint (450, 50),
    which it does not reach within the episode, seen in only half of the slots."""
    s = load_scenario("approach")
    eve = dc.replace(s.eves[0], pattern="waypoints", start=(100.0, 550.0, 60.0), waypoints=((450.0, 50.0),),
                     speed_mps=3.0)
    return dc.replace(s, observation=dc.replace(s.observation, eve_detect_prob=0.5), eves=(eve,))


@pytest.fixture(scope="module")
def scenario():
    return gappy_crossing()


@pytest.fixture(scope="module")
def predictor(scenario):
    return train_predictor(scenario, episodes=40, epochs=20, seed=0)


@pytest.fixture(scope="module")
def held_out(scenario):
    return collect_histories(scenario, episodes=10, seed=5000)


def rmse_m(estimate, target):
    return float(np.sqrt(((estimate - target) ** 2).sum(axis=-1).mean()))


def straight_tracks(windows=2000, history=10, noise_m=1.0, detect_prob=0.6, seed=0):
    """Constant-velocity tracks (4, -3, 1) m/s from random starts, 1 s slots, with
    noise and gaps: histories [S, Z, 4] and the true positions at the last row."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(0.0, 400.0, (windows, 1, 3))
    truth = start + np.arange(history)[None, :, None] * np.array([4.0, -3.0, 1.0])
    mask = rng.uniform(size=(windows, history, 1)) < detect_prob
    seen = truth + noise_m * rng.standard_normal(truth.shape)
    hist = np.concatenate([np.where(mask, seen, 0.0), mask.astype(float)], axis=-1)
    return hist, truth[:, -1]


def test_collected_histories_hold_every_slot_of_every_eve_with_true_targets(scenario):
    hist, target, pattern = collect_histories(scenario, episodes=3, seed=1, num_envs=2)
    slots = scenario.time.slots + 1
    assert hist.shape == (3 * slots, scenario.observation.history, 4)
    assert target.shape == (3 * slots, 3) and pattern.shape == (3 * slots,)
    seen = hist[:, -1, 3] == 1.0
    # a seen current row is the true position plus 1 m noise
    assert np.abs(hist[seen, -1, :3] - target[seen]).max() < 6.0
    assert np.all(hist[~seen, -1] == 0.0)


@pytest.mark.slow
def test_lstm_beats_last_observed_on_unseen_current_rows_of_held_out_episodes(predictor, held_out):
    hist, target, _ = held_out
    unseen = (hist[:, -1, 3] == 0) & (hist[:, :, 3] == 1).any(axis=1)  # something seen to track from
    lstm = predictor.estimate(hist)[unseen, :3]
    last = last_observed_estimate(hist)[unseen]
    assert rmse_m(lstm, target[unseen]) < 0.6 * rmse_m(last, target[unseen])


def test_kalman_filter_tracks_a_straight_line_through_noise_and_gaps_better_than_last_observed():
    hist, truth = straight_tracks()
    unseen = (hist[:, -1, 3] == 0) & (hist[:, :, 3] == 1).any(axis=1)
    kalman = kalman_estimate(hist, slot_s=1.0, noise_m=1.0)
    last = last_observed_estimate(hist)
    assert rmse_m(kalman[unseen], truth[unseen]) < 0.5 * rmse_m(last[unseen], truth[unseen])
    assert rmse_m(kalman, truth) < rmse_m(last, truth)


def test_kalman_filter_returns_the_last_position_exactly_when_every_row_is_seen_without_noise():
    hist, truth = straight_tracks(noise_m=0.0, detect_prob=1.0)
    hist[:3, :, :3] += np.random.default_rng(1).normal(0, 20, (3, 10, 3))  # erratic tracks too
    assert np.array_equal(kalman_estimate(hist, slot_s=1.0, noise_m=0.0), hist[:, -1, :3])


def test_baselines_fall_back_when_nothing_was_seen_in_the_window():
    hist = np.zeros((2, 10, 4))
    centre = np.array([1.0, 2.0, 3.0])
    assert np.array_equal(last_observed_estimate(hist), np.zeros((2, 3)))
    assert np.array_equal(last_observed_estimate(hist, fallback_m=centre), np.tile(centre, (2, 1)))
    assert np.array_equal(kalman_estimate(hist, 1.0, 1.0, fallback_m=centre), np.tile(centre, (2, 1)))


def test_estimate_is_the_observation_when_seen_the_prediction_otherwise(predictor, held_out, scenario):
    hist, _, _ = held_out
    estimate = predictor.estimate(hist)
    seen = hist[:, -1, 3] == 1
    assert estimate.shape == (len(hist), 4)
    assert np.array_equal(estimate[:, 3], hist[:, -1, 3])
    assert np.array_equal(estimate[seen, :3], hist[seen, -1, :3])
    with torch.no_grad():
        raw = predictor(torch.as_tensor(hist[~seen], dtype=torch.float32)).numpy()
    np.testing.assert_allclose(estimate[~seen, :3], raw, atol=1e-4)
    # one history, and a window where nothing was seen: a prediction inside the world
    low, high = world_bounds(scenario)
    single = predictor.estimate(hist[0])
    assert single.shape == (4,) and np.array_equal(single, estimate[0])
    blind = predictor.estimate(np.zeros((10, 4)))
    assert blind[3] == 0 and np.all(blind[:3] >= low) and np.all(blind[:3] <= high)


def test_a_window_with_nothing_seen_is_predicted_from_the_learnt_prior(predictor, scenario, held_out):
    """Such windows come mostly from an episode's first slots, where the Eve is near its start,
    (100, 550, 60) here, about 290 m from the world's centre; a few from long gaps later on.
    The prior is one position for all of them (the mean), far closer than the centre."""
    hist, target, _ = held_out
    blind = (hist[:, :, 3] == 0).all(axis=1)
    low, high = world_bounds(scenario)
    centre = np.tile((low + high) / 2, (blind.sum(), 1))
    assert blind.sum() > 5
    assert rmse_m(predictor.estimate(hist[blind])[:, :3], target[blind]) < 0.4 * rmse_m(centre, target[blind])


def test_fine_tuning_returns_a_finite_mean_loss_and_keeps_the_estimates_sound(scenario, held_out):
    hist, target, _ = held_out
    model = train_predictor(scenario, episodes=None, epochs=1, data=(hist, target))  # with data, episodes is unused
    loss = fine_tune(model, hist, target, steps=5)
    assert np.isfinite(loss) and loss >= 0
    assert np.all(np.isfinite(model.estimate(hist)))


def test_save_and_load_round_trip_gives_identical_estimates(predictor, held_out):
    buffer = io.BytesIO()
    torch.save({"config": predictor.config(), "state_dict": predictor.state_dict()}, buffer)
    buffer.seek(0)
    saved = torch.load(buffer)
    loaded = EvePredictor.from_config(saved["config"], saved["state_dict"])
    hist = held_out[0][:500]
    assert loaded.config() == predictor.config()
    assert np.array_equal(loaded.estimate(hist), predictor.estimate(hist))


@pytest.fixture(scope="module")
def stepped(scenario):
    """A batch of 4 copies, 12 slots into their episodes."""
    sim = BatchedSimulator(scenario, 4, seed=3)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(12):
        sim.step(rng.uniform(-1, 1, (4, sim.n_uavs, 4)))
    return sim


def test_transform_shrinks_each_eve_history_to_its_estimate(scenario, predictor, stepped):
    sim = stepped
    transform = EveEstimateTransform(scenario, predictor)
    M, Z = scenario.n_eves, scenario.observation.history
    obs_alice, obs_bobs = transform.observations(sim.obs_alice, sim.obs_bobs, sim.eve_hist)
    state = transform.state(sim.state, sim.eve_hist)
    expected = predictor.estimate(sim.eve_hist.astype(np.float32)).astype(np.float32).reshape(4, M * 4)
    for raw, new, names, layout in [(sim.obs_alice, obs_alice, transform.observation_names("alice"),
                                     observation_layout(scenario, "alice")),
                                    (sim.obs_bobs[:, 0], obs_bobs[:, 0], transform.observation_names("bob_0"),
                                     observation_layout(scenario, "bob_0")),
                                    (sim.state, state, transform.state_names(), state_layout(scenario))]:
        keep = len(layout) - M * Z * 4
        assert new.dtype == np.float32 and new.shape == (4, keep + M * 4) == (4, len(names))
        assert names[:keep] == layout.names[:keep]
        assert names[keep:] == ("eve_0.est.x_m", "eve_0.est.y_m", "eve_0.est.z_m", "eve_0.seen")
        assert np.array_equal(new[:, :keep], raw[:, :keep])
        assert np.array_equal(new[:, keep:], expected)
    space = transform.state_space()
    assert all(space.contains(row) for row in state)
    assert all(transform.observation_space("alice").contains(row) for row in obs_alice)


def test_transform_of_one_observation_equals_the_batched_form(scenario, predictor, stepped):
    sim = stepped
    transform = EveEstimateTransform(scenario, predictor)
    obs_alice, obs_bobs = transform.observations(sim.obs_alice, sim.obs_bobs, sim.eve_hist)
    for b in range(4):
        np.testing.assert_allclose(transform.observation("alice", sim.obs_alice[b]), obs_alice[b], atol=1e-4)
        np.testing.assert_allclose(transform.observation("bob_0", sim.obs_bobs[b, 0]), obs_bobs[b, 0], atol=1e-4)
    # reading the histories back from the vectors gives the same as passing them
    again_alice, _ = transform.observations(sim.obs_alice, sim.obs_bobs)
    np.testing.assert_array_equal(again_alice, obs_alice)
    np.testing.assert_array_equal(transform.state(sim.state), transform.state(sim.state, sim.eve_hist))


def test_transform_refuses_a_predictor_built_for_another_history(scenario):
    other = dc.replace(scenario, observation=dc.replace(scenario.observation, history=5))
    with pytest.raises(ValueError, match="history"):
        EveEstimateTransform(scenario, EvePredictor(other))


def test_transform_names_every_eve_and_gives_each_blind_eve_its_own_prior():
    """Untrained, the per-Eve priors are the Eves' start positions: with nothing seen,
    Eve m's estimate is Eve m's start, and its seen bit is 0."""
    s = load_scenario("extended")
    transform = EveEstimateTransform(s, EvePredictor(s))
    tail = transform.state_names()[-12:]
    assert tail == tuple(f"eve_{m}.{entry}" for m in range(3) for entry in ("est.x_m", "est.y_m", "est.z_m", "seen"))
    block = transform.estimates(np.zeros((2, 3, s.observation.history, 4))).reshape(2, 3, 4)
    starts = np.array([e.start for e in s.eves])
    np.testing.assert_allclose(block[..., :3], np.broadcast_to(starts, (2, 3, 3)), atol=1e-3)
    assert np.all(block[..., 3] == 0)


def test_the_package_exports_each_part_under_its_old_path():
    from marjam import learning
    from marjam.learning import predictor as package
    from marjam.learning.predictor import baselines, fitting, model, transform, wrapper

    assert package.EvePredictor is model.EvePredictor and package.EveEstimateTransform is transform.EveEstimateTransform
    assert package.EveEstimateWrapper is wrapper.EveEstimateWrapper
    assert (package.train_predictor, package.fine_tune, package.collect_histories) == (
        fitting.train_predictor, fitting.fine_tune, fitting.collect_histories)
    assert (package.rmse_report, package.kalman_estimate, package.last_observed_estimate) == (
        baselines.rmse_report, baselines.kalman_estimate, baselines.last_observed_estimate)
    assert all(getattr(learning, name) is getattr(package, name) for name in package.__all__ if hasattr(learning, name))


def test_the_same_seed_trains_and_fine_tunes_the_same_weights_bit_for_bit(scenario, held_out):
    a, b = (train_predictor(scenario, episodes=3, epochs=2, seed=7) for _ in range(2))
    assert all(torch.equal(a.state_dict()[k], v) for k, v in b.state_dict().items())
    hist, target, _ = held_out
    assert fine_tune(a, hist, target, steps=3, seed=1) == fine_tune(b, hist, target, steps=3, seed=1)
    assert all(torch.equal(a.state_dict()[k], v) for k, v in b.state_dict().items())
