"""Learning controllers and their parts: SAC-CVAE, SAC, DDPG, TD3 and PPO agents, the centralised
trainer, networks, replay, the Eve predictor, decentralised execution."""

from .algorithms import ALGORITHMS
from .ddpg import DDPG, TD3, DDPGConfig, TD3Config
from .ppo import PPO, PPOConfig
from .predictor import (
                        EveEstimateTransform,
                        EvePredictor,
                        collect_histories,
                        fine_tune,
                        kalman_estimate,
                        last_observed_estimate,
                        rmse_report,
                        train_predictor,
)
from .sac import SAC, SACCVAE, SACCVAEConfig, SACConfig
from .trained import DecentralisedPolicy, load_trained
from .trainer import LearnedPolicy, TrainConfig, Trainer, train
