"""TorchRL on marjam: a batched TorchRL environment and TorchRL's own multi-agent learners.

`MarjamTorchEnv` is the scenario as a TorchRL `EnvBase` (B copies, the agents grouped by role);
`TorchRLPolicy` plays a TorchRL policy under marjam's evaluation protocol
(docs/MODEL.md, "Evaluation protocol"); `train_mappo`
and `train_masac` train TorchRL's MAPPO (`ClipPPOLoss`) and multi-agent SAC (`SACLoss`) on it,
each with its settings in one dataclass (`MAPPOConfig`, `MASACConfig`); `EXTERNAL_ALGORITHMS`
names them for experiment files (``torchrl-mappo``, ``torchrl-masac``), and
`load_torchrl_policy` reads a trained one back from its run folder.  `marjam.torchrl.benchmarl_task`
(imported on its own: it needs BenchMARL) makes the scenario a BenchMARL task.
Needs TorchRL and tensordict: ``pip install 'marjam[torchrl]'``.
"""

try:
    import tensordict  # noqa: F401
    import torchrl  # noqa: F401
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(f"marjam.torchrl needs TorchRL and tensordict ({exc}): pip install 'marjam[torchrl]'") from None

from .algorithms import EXTERNAL_ALGORITHMS, load_torchrl_policy, load_torchrl_run, train_external
from .env import ALICE_GROUP, JAMMER_GROUP, MarjamTorchEnv
from .mappo import MAPPOConfig, train_mappo
from .masac import MASACConfig, train_masac
from .policy import TorchRLPolicy

__all__ = ["ALICE_GROUP", "EXTERNAL_ALGORITHMS", "JAMMER_GROUP", "MAPPOConfig", "MASACConfig", "MarjamTorchEnv",
           "TorchRLPolicy", "load_torchrl_policy", "load_torchrl_run", "train_external", "train_mappo", "train_masac"]
