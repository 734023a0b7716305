"""Network building blocks shared by the learning algorithms."""

import math

import torch
from torch import nn


def mlp(in_dim, out_dim, hidden=(256, 256)):
    """Fully connected ReLU network (the paper: two ReLU hidden layers)."""
    layers, last = [], in_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class EnsembleLinear(nn.Module):
    """`n` independent linear layers applied in one batched matmul: x [n, B, in] -> [n, B, out]."""

    def __init__(self, n, in_dim, out_dim):
        super().__init__()
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation
        self.weight = nn.Parameter(torch.empty(n, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n, 1, out_dim).uniform_(-bound, bound))

    def forward(self, x):
        return torch.baddbmm(self.bias, x, self.weight)


def ensemble_mlp(n, in_dim, out_dim, hidden=(256, 256)):
    """`n` independent ReLU MLPs of one shape run as one: x [n, B, in] -> [n, B, out].

    The actors of the `per-agent` layout are such an ensemble (one member per UAV,
    each input zero-padded to the widest): one batched matmul per layer instead
    of one small matmul per UAV, which halved SAC-CVAE's update time on 2 UAVs.
    """
    layers, last = [], in_dim
    for width in hidden:
        layers += [EnsembleLinear(n, last, width), nn.ReLU()]
        last = width
    layers.append(EnsembleLinear(n, last, out_dim))
    return nn.Sequential(*layers)


class QEnsemble(nn.Module):
    """`n` Q networks Q_i(s, a) fused into one ensemble: one pass evaluates them all
    (SAC and TD3: the twin Q, n = 2; DDPG: n = 1)."""

    def __init__(self, state_dim, action_dim, hidden=(256, 256), n=2):
        super().__init__()
        self.n = n
        self.net = ensemble_mlp(n, state_dim + action_dim, 1, hidden)

    def forward(self, state, action):
        """[n, B] Q values of every network."""
        x = torch.cat([state, action], dim=-1)
        return self.net(x.unsqueeze(0).expand(self.n, -1, -1)).squeeze(-1)


LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class SquashedGaussian(nn.Module):
    """`n` Gaussian policies squashed by `scale * tanh` onto [-scale, scale]^dim, run as one ensemble.

    `forward(x [n, B, in])` returns a reparameterised sample [n, B, out] and its
    log-density [n, B] (with the tanh correction); `forward(x, deterministic=True)`
    the mode `scale * tanh(mean)` and None.
    """

    def __init__(self, in_dim, out_dim, hidden=(256, 256), scale=1.0, n=1):
        """`scale`: one number, or one per output dimension (SAC-CVAE's latents and residual)."""
        super().__init__()
        self.net = ensemble_mlp(n, in_dim, 2 * out_dim, hidden)
        if isinstance(scale, int | float):
            self.scale, self._log_scale = float(scale), math.log(scale)
        else:  # not in the state dict: it is the config's, and checkpoints predate it
            self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32), persistent=False)
            self.register_buffer("_log_scale", self.scale.log(), persistent=False)

    def forward(self, x, deterministic=False):
        mean, log_std = self.net(x).chunk(2, dim=-1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        if deterministic:
            return self.scale * torch.tanh(mean), None
        std = log_std.exp()
        u = mean + std * torch.randn_like(mean)
        # log N(u; mean, std) - log |d(scale tanh u)/du|, summed over dimensions
        log_prob = (-0.5 * ((u - mean) / std) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (self._log_scale + 2.0 * (math.log(2.0) - u - nn.functional.softplus(-2.0 * u))).sum(-1)
        return self.scale * torch.tanh(u), log_prob


class CVAE(nn.Module):
    """`n` conditional VAEs run as one ensemble: encoder q(z | a, c) and decoder p(a | z, c)
    (paper Section V-C), on [n, B, ...] tensors.

    The decoder's tanh keeps decoded actions inside the action box.
    """

    def __init__(self, action_dim, condition_dim, latent_dim, hidden=(256, 256), n=1):
        super().__init__()
        self.encoder = ensemble_mlp(n, action_dim + condition_dim, 2 * latent_dim, hidden)
        self.decoder = ensemble_mlp(n, latent_dim + condition_dim, action_dim, hidden)

    def encode(self, action, condition):
        mean, log_std = self.encoder(torch.cat([action, condition], dim=-1)).chunk(2, dim=-1)
        return mean, log_std.clamp(-4.0, 15.0)

    def decode(self, latent, condition):
        return torch.tanh(self.decoder(torch.cat([latent, condition], dim=-1)))

    def terms(self, action, condition):
        """The two terms of J_C (Eq. 27), each summed over the members and a mean over the batch:
        (reconstruction error, KL(q(z | a, c) || N(0, I)) in nats)."""
        mean, log_std = self.encode(action, condition)
        latent = mean + log_std.exp() * torch.randn_like(mean)
        reconstruction = ((self.decode(latent, condition) - action) ** 2).sum(-1).mean(-1).sum()
        kl = 0.5 * (mean ** 2 + (2 * log_std).exp() - 2 * log_std - 1.0).sum(-1).mean(-1).sum()
        return reconstruction, kl

    def loss(self, action, condition, kl_weight):
        """J_C (Eq. 27): reconstruction error + kl_weight * KL (`terms`); returns (J_C, reconstruction error)."""
        reconstruction, kl = self.terms(action, condition)
        return reconstruction + kl_weight * kl, reconstruction
