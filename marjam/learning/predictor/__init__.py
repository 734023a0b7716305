"""LSTM-assisted prediction of the Eves' current positions (paper Section V-C;
docs/MODEL.md, "Eves: motion, observation and prediction").

Every UAV's observation, and the state, ends with each Eve's masked history:
``Z`` rows ``(x_m, y_m, z_m, mask)``, oldest first, the last row being the
current slot (zeros with mask 0 where Eve was not seen, `marjam.sim.layout`).  The
paper replaces that ``M x Z x 4`` block by one position per Eve: the observed
position when Eve is seen this slot, the LSTM's prediction otherwise.  The
estimate is a transform over the simulator's outputs, not a part of any policy:

- `model`: `EvePredictor`, the LSTM (paper Eqs. forget / input / output gate, one
  `torch.nn.LSTM` layer) over the Z rows and a linear head, and what it reads;
- `transform`: `EveEstimateTransform`, which shrinks observations and state,
  replacing each Eve's history by ``(x, y, z, seen)``; the networks read its
  output (`marjam.learning.inputs`) and evaluations record its `estimates`
  (`marjam.evaluation.evaluate`, from a learned policy's ``estimator``);
- `wrapper`: `EveEstimateWrapper`, the same transform over the PettingZoo
  environment (`marjam.parallel_env`);
- `fitting`: `collect_histories`, `train_predictor`, `cached_predictor`, `fine_tune`:
  its training data, drawn from the scenario's own Eve patterns under random UAV
  actions, its first training (once per scenario content, cached beside the run
  folders) and its periodic fine-tuning (the trainer's);
- `baselines`: `last_observed_estimate`, `kalman_estimate` and `rmse_report`,
  which compares the three per Eve pattern (``benchmarks/predictor_rmse.py``).

Everything is importable from here, as before the split.
"""

from .baselines import (
           ESTIMATORS,
           TEST_SEED_OFFSET,
           kalman_estimate,
           last_observed_estimate,
           rmse_report,
           static_variant,
)
from .fitting import CURRENT_DROP_PROB, cached_predictor, collect_histories, fine_tune, train_predictor
from .model import ROW_FEATURES, EvePredictor, default_offset_scale_m
from .transform import EveEstimateTransform
from .wrapper import EveEstimateWrapper

__all__ = ["CURRENT_DROP_PROB", "ESTIMATORS", "ROW_FEATURES", "TEST_SEED_OFFSET", "EveEstimateTransform",
           "EveEstimateWrapper", "EvePredictor", "cached_predictor", "collect_histories", "default_offset_scale_m", "fine_tune",
           "kalman_estimate", "last_observed_estimate", "rmse_report", "static_variant", "train_predictor"]
