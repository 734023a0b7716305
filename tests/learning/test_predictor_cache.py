"""The Eve predictor is fitted once per scenario content and shared by the runs beside each other."""

import warnings

import pytest
import torch

from marjam.learning.predictor import fitting
from marjam.learning.trainer import PREDICTOR_CACHE, TrainConfig, Trainer

SHORT = {"name": "short", "time": {"slots": 12}}
RUN = dict(algo="sac-cvae", steps=24, envs=2, eval_every=24, eval_episodes=1, learning_starts=24,
           predictor_episodes=2, predictor_epochs=1)


def _predictor_weights(trainer):
    return trainer.predictor.state_dict()


def test_runs_of_a_seed_grid_share_one_fitted_predictor(tmp_path, monkeypatch):
    first = Trainer(SHORT, TrainConfig(**RUN, seed=0), out=tmp_path / "seed0", progress=False)
    cached = list((tmp_path / PREDICTOR_CACHE).glob("predictor-*.safetensors"))
    assert len(cached) == 1

    def no_fitting(*args, **kwargs):
        raise AssertionError("fitted again, though the cache holds this scenario's predictor")

    monkeypatch.setattr(fitting, "train_predictor", no_fitting)
    second = Trainer(SHORT, TrainConfig(**RUN, seed=1), out=tmp_path / "seed1", progress=False)
    a, b = _predictor_weights(first), _predictor_weights(second)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_another_scenario_content_or_fitting_setting_gets_its_own_fit(tmp_path):
    Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "a", progress=False)
    Trainer({**SHORT, "name": "renamed"}, TrainConfig(**RUN), out=tmp_path / "b", progress=False)  # same content
    Trainer({"name": "short", "time": {"slots": 13}}, TrainConfig(**RUN), out=tmp_path / "c", progress=False)
    Trainer(SHORT, TrainConfig(**{**RUN, "predictor_epochs": 2}), out=tmp_path / "d", progress=False)
    assert len(list((tmp_path / PREDICTOR_CACHE).glob("predictor-*.safetensors"))) == 3


def test_a_corrupt_cached_predictor_is_fitted_again_with_a_warning(tmp_path):
    Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "a", progress=False)
    (path,) = (tmp_path / PREDICTOR_CACHE).glob("predictor-*.safetensors")
    data = bytearray(path.read_bytes())
    data[-1] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.warns(UserWarning, match="fitting it again"):
        Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "b", progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "c", progress=False)  # the refit is sound again


def test_a_run_that_loads_the_cached_predictor_starts_as_one_that_fitted_it(tmp_path):
    fitted = Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "a", progress=False)
    loaded = Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "b", progress=False)
    a, b = fitted.agent.state_dict(), loaded.agent.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)  # loading draws nothing from the run's generator


def test_a_run_says_first_that_it_fits_the_predictor_or_loads_it_and_the_fit_has_a_bar(tmp_path, capsys):
    Trainer(SHORT, TrainConfig(**RUN), out=tmp_path / "seed0", progress=True)
    err = capsys.readouterr().err
    said = err.index("marjam: fitting the LSTM Eve predictor on 2 episodes of short's Eve patterns (1 epochs); "
                     f"cached in {tmp_path / PREDICTOR_CACHE}")
    assert said < err.index("LSTM predictor fit")  # the line, then the bar
    Trainer(SHORT, TrainConfig(**RUN, seed=1), out=tmp_path / "seed1", progress=True)
    assert "marjam: the LSTM Eve predictor fitted before for short, from" in capsys.readouterr().err
    Trainer(SHORT, TrainConfig(**RUN, seed=2), out=tmp_path / "seed2", progress=False)
    assert capsys.readouterr().err == ""  # a quiet run (an experiment's) says nothing
