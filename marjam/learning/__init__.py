"""Learning controllers and their parts: networks, replay, SAC / SAC-CVAE trainers, the Eve predictor."""

from .predictor import (EveEstimateTransform, EvePredictor, collect_histories, fine_tune, kalman_estimate,
                        last_observed_estimate, rmse_report, train_predictor)
from .policy import DecentralisedPolicy, load_trained
from .sac import SAC, SACConfig
from .trainer import LearnedPolicy, TrainConfig, Trainer, train
