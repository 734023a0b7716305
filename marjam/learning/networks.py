"""Network building blocks shared by the learning algorithms."""

import math

import torch
from torch import nn


def mlp(in_dim, out_dim, hidden=(256, 256), layer_norm=False):
    """Fully connected ReLU network (the paper: two ReLU hidden layers); `layer_norm`: each hidden
    layer normalised before its ReLU (`hidden_layer`)."""
    layers, last = [], in_dim
    for width in hidden:
        layers += hidden_layer(nn.Linear(last, width), width, layer_norm)
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


def hidden_layer(linear, width, layer_norm):
    """A hidden layer: `linear`, then (with `layer_norm`) a LayerNorm without affine parameters,
    then ReLU.  Normalised critics keep their targets from running away when few updates fit
    many transitions (Ball et al. 2023, RLPD); without affine parameters the norm adds none, so
    one norm serves every member of an ensemble."""
    return [linear, *([nn.LayerNorm(width, elementwise_affine=False)] if layer_norm else []), nn.ReLU()]


class EnsembleLinear(nn.Module):
    """`n` independent linear layers applied in one batched matmul: x [k, B, in] -> [k, B, out].

    `members`: for each of the k inputs, which of the n layers it runs through (a network shared
    by several inputs gets the gradient of each); None: input i through layer i (k = n)."""

    def __init__(self, n, in_dim, out_dim, members=None):
        super().__init__()
        bound = 1.0 / math.sqrt(in_dim)  # nn.Linear's default initialisation
        self.weight = nn.Parameter(torch.empty(n, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(n, 1, out_dim).uniform_(-bound, bound))
        # not in the state dict: the layout's, rebuilt from the run's config
        self.register_buffer("members", None if members is None else torch.as_tensor(members, dtype=torch.long),
                             persistent=False)

    def forward(self, x):
        if self.members is None:
            return torch.baddbmm(self.bias, x, self.weight)
        return torch.baddbmm(self.bias[self.members], x, self.weight[self.members])


def ensemble_mlp(n, in_dim, out_dim, hidden=(256, 256), members=None, layer_norm=False):
    """`n` independent ReLU MLPs of one shape run as one: x [k, B, in] -> [k, B, out], input i
    through MLP ``members[i]`` (default: MLP i, k = n); `layer_norm` as `hidden_layer`'s.

    The actors of the `per-agent` layout are such an ensemble (one member per UAV,
    each input zero-padded to the widest): one batched matmul per layer instead
    of one small matmul per UAV, which halved SAC-CVAE's update time on 2 UAVs.
    The `shared-jammers` layout runs every jammer's input through one member.
    """
    layers, last = [], in_dim
    for width in hidden:
        layers += hidden_layer(EnsembleLinear(n, last, width, members), width, layer_norm)
        last = width
    layers.append(EnsembleLinear(n, last, out_dim, members))
    return nn.Sequential(*layers)


class QEnsemble(nn.Module):
    """`n` Q networks Q_i(s, a) fused into one ensemble: one pass evaluates them all
    (SAC and TD3: the twin Q, n = 2; DDPG: n = 1)."""

    def __init__(self, state_dim, action_dim, hidden=(256, 256), n=2, layer_norm=False):
        super().__init__()
        self.n = n
        self.net = ensemble_mlp(n, state_dim + action_dim, 1, hidden, layer_norm=layer_norm)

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

    def __init__(self, in_dim, out_dim, hidden=(256, 256), scale=1.0, n=1, members=None):
        """`scale`: one number, or one per output dimension (SAC-CVAE's latents and residual);
        `members` as `ensemble_mlp`'s."""
        super().__init__()
        self.net = ensemble_mlp(n, in_dim, 2 * out_dim, hidden, members)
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

    def __init__(self, action_dim, condition_dim, latent_dim, hidden=(256, 256), n=1, members=None):
        super().__init__()
        self.encoder = ensemble_mlp(n, action_dim + condition_dim, 2 * latent_dim, hidden, members)
        self.decoder = ensemble_mlp(n, latent_dim + condition_dim, action_dim, hidden, members)

    def encode(self, action, condition):
        mean, log_std = self.encoder(torch.cat([action, condition], dim=-1)).chunk(2, dim=-1)
        return mean, log_std.clamp(-4.0, 15.0)

    def decode(self, latent, condition, shift=0.0):
        """The decoded action; `shift` is added inside the tanh (a residual in pre-tanh space)."""
        return torch.tanh(self.decoder(torch.cat([latent, condition], dim=-1)) + shift)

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
