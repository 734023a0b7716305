"""The conventional SAC of paper Section V-B and SAC-CVAE (V-C, Algorithms 1-2), which refines it.

`SAC` is the paper's conventional SAC with its state-value net (Haarnoja et al. 2018).
`SACCVAE` keeps its critics and overrides what the paper changes (docs/MODEL.md, "Algorithms"):
the actor becomes a latent Gaussian policy whose latents an advantage-conditioned CVAE decodes
into actions, its loss is the refined J_pi, and the CVAE trains by J_C for the first K updates.
Equation numbers are those of ``paper.tex``: J_V (22), J_Q (23), J_pi (24), the condition c
(25), the advantage zeta (26), J_C (27), the refined J_pi (29).

V(s) and the twin Q(s, a) are centralised (global state, joint action); in the ``per-agent``
actor layout each UAV's CVAE reads its own observation too, with the condition c_i = o_i || zeta.
"""

import copy
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import torch
from torch import nn

from ..validation import CROSS_CHECKS, setting
from .actor_critic import ActorCritic, frozen, soft_update
from .networks import CVAE, QEnsemble, SquashedGaussian, mlp


@dataclass
class SACConfig:
    """Hyper-parameters of SAC; defaults are the paper's where it states them.

    A config's `asdict` is hashed into its run's identity and saved in checkpoints and records,
    so SAC's stays the dict it was when one config served both algorithms: it holds SAC-CVAE's
    fields too (SAC ignores them), and `use_cvae`; a field added since has a ``legacy`` value,
    left out of the identity at that value.  `SACCVAEConfig` differs in `use_cvae` and its own fields.
    """

    use_cvae: bool = False
    """Which algorithm the config is for, fixed by its class (SAC: false, `SACCVAEConfig`: true),
    not a switch: the class picks the algorithm.  Kept, and still accepted at its one value, so
    that saved configs and run identities, which hold it, read as before."""
    batch_size: int = setting(256, ge=1, le=65_536)
    """Minibatch size (the paper: 128, its preset `marjam.runs.settings`; 256 with 1/8 of an
    update per env step reached quality sooner, measured)."""
    gamma: float = setting(0.9, gt=0, lt=1)
    """Discount factor (paper).  Where the scenario's budget binds a run of SAC-CVAE that sets none
    takes 0.97 instead (`marjam.runs.settings.DISCOUNT_WHERE_BUDGET_BINDS`)."""
    hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """Hidden layers of the actors and critics: two ReLU layers (paper); widths ours."""
    lr: float = setting(3e-4, gt=0, le=1)
    """Adam learning rate of every network and of the temperature (ours)."""
    tau: float = setting(0.005, gt=0, le=1)
    """Soft update rate of the target state-value net (ours)."""
    initial_alpha: float = setting(0.1, gt=0)
    """Initial temperature; tuned automatically towards the target entropy."""
    target_entropy_per_dim: float = -1.0
    """Target entropy per latent (SAC-CVAE) or action (SAC) dimension: -dim, as usual."""
    cvae_hidden: tuple[int, ...] = setting((256, 256), nonempty=True, ge=1, le=8192)
    """SAC-CVAE: hidden layers of the CVAE's encoder and decoder (ours; A2PO uses 750)."""
    latent_per_action: int = setting(2, ge=1, le=64)
    """SAC-CVAE: latent dimensions per action dimension (A2PO: twice the action size)."""
    latent_scale: float = setting(2.0, gt=0)
    """SAC-CVAE: the actor's latents are squashed onto [-latent_scale, latent_scale] (most of N(0, 1))."""
    cvae_updates: int = setting(50_000, ge=0)
    """SAC-CVAE: K of Algorithm 2 (`SACCVAEConfig.cvae_updates`, whose default is 475); SAC's
    config keeps 50,000, the value SAC-CVAE's update of 27b71ef ran, for its identity."""
    kl_weight: float = setting(0.1, ge=0)
    """SAC-CVAE: iota, the KL weight of J_C, on J_C's sums over the action and latent dimensions.
    Ours: 1.0 collapsed the posterior online (the decoder ignored the latent, leaving the actor no
    say: no learning in 20,000 steps, measured); 0.1 keeps the latent informative.  A2PO's 1.0 is
    on per-dimension means, which is 0.5 in this summed convention: the 1.0 rejected was twice it."""
    q_scale: float = setting(2.5, ge=0)
    """SAC-CVAE: lambda's scale in the refined J_pi (`SACCVAEConfig.q_scale`, whose default is 1);
    SAC's config keeps 2.5, the value SAC-CVAE's update of 27b71ef ran, for its identity."""
    zeta_star: float = 1.0
    """SAC-CVAE: the optimal advantage condition zeta* (paper: 1)."""
    critic_layer_norm: bool = setting(False, legacy=False)
    """Layer-normalise the hidden layers of the critics (V, the twin Q and SAC-CVAE's behaviour V;
    RLPD's): beyond the paper, a lever for the multi-UAV scenarios (benchmarks/README.md,
    "Learners that coordinate")."""


@dataclass
class SACCVAEConfig(SACConfig):
    """Hyper-parameters of SAC-CVAE: `SACConfig`'s fields, the CVAE's among them used, and the
    fields below, added since runs were first saved: each has the ``legacy`` value that a config
    saved before it meant, so SAC's config, and every run made before, are what they were.

    The defaults are the update with the CVAE frozen early and a residual actor (docs/MODEL.md,
    "Algorithms"): the temperature at its own rate with a floor, the regulariser's mean, zeta
    against a behaviour value, lambda fixed at 1, the CVAE frozen after 475 updates and a residual
    of 0.7 inside the decoder's tanh, chosen over the update of 27b71ef (the fields' legacy values
    with `moved_defaults`) and then over the same update without the residual (`earlier_defaults`)
    by the evaluation protocol's rule (docs/MODEL.md, "Algorithms").  The ``paper`` preset runs
    the update of 27b71ef."""

    moved_defaults: ClassVar[dict] = {"q_scale": 2.5, "cvae_updates": 50_000}
    """Fields `SACConfig` had before these were added whose default moved with them, at what the
    update of 27b71ef ran: with the fields' legacy values, that update (`marjam.runs.settings`'s
    ``paper`` preset, the report's "SAC-CVAE (update of 27b71ef)")."""
    earlier_defaults: ClassVar[dict] = {"eeaa927": {"residual": 0.0, "residual_space": "action"}}
    """{commit: the fields whose defaults have moved since, at what they were there}: the defaults of
    that commit are today's with these values, named in the report "SAC-CVAE (update of eeaa927)",
    so that a run of them alone at a grid point never reads as today's defaults."""
    use_cvae: bool = True
    cvae_updates: int = setting(475, ge=0)
    """K of Algorithm 2: the CVAE trains for the first K updates, then is frozen.  Trained on the
    buffer its own decoder fills, the CVAE's latent stops carrying information and the actor
    loses its say, so it is frozen while the latent still does; a count, not a fraction of the
    run, since that collapse runs in updates.  What it measured: docs/MODEL.md, "Algorithms".
    The update of 27b71ef ran 50,000."""
    q_scale: float = setting(1.0, ge=0)
    """lambda's scale in the refined J_pi: lambda = q_scale where `q_normalised` is false (1: the
    Q term at SAC's own weight), q_scale / mean |Q| where it is true (A2PO's main.py runs 1.0;
    the update of 27b71ef ran 2.5, TD3+BC's and the default of A2PO's class)."""
    alpha_lr: float | None = setting(3e-3, gt=0, le=1, legacy=None)
    """Adam learning rate of the temperature; None: `lr`'s.  Adam moves log alpha by about its
    learning rate per update, so at `lr` (3e-4) and the fast pace (4,750 updates in 40,000 env
    steps) alpha can fall only from 0.1 to 0.024 and the latent entropy never leaves its maximum;
    3e-3 lets it reach its target within a run (benchmarks/README.md, "SAC-CVAE's actor")."""
    alpha_min: float = setting(0.01, ge=0, lt=1, legacy=0.0)
    """A floor under the temperature (beyond the paper): log alpha is clamped at log(alpha_min)
    after each step; 0: no floor.  Why, and what it measured: docs/MODEL.md, "Algorithms"."""
    regulariser: Literal["sum", "mean"] = setting("mean", legacy="sum")
    """How ||a - a_zeta||^2 of the refined J_pi reduces over the joint action: "mean" (A2PO's
    mse), so its weight does not grow with the number of UAVs; "sum" (8 terms on approach, 16 on
    extended) outweighs the Q term several times over (benchmarks/README.md, "SAC-CVAE's actor")."""
    lambda_without_bonus: bool = setting(True, legacy=False)
    """Where `q_normalised`: lambda = q_scale / mean |Q| with the latent-entropy bonus the soft Q
    carries taken out (gamma alpha H / (1 - gamma), H the batch's latent entropy), as A2PO's
    critic has none; False: on the soft Q, which makes lambda about 5x smaller while alpha is large."""
    q_normalised: bool = setting(False, legacy=True)
    """lambda = q_scale / mean |Q| (A2PO's, TD3+BC's), or False: lambda = q_scale, fixed (beyond
    the paper): online, mean |Q| grows with the value's level while the Q gradient on the action
    does not.  What it measured: docs/MODEL.md, "Algorithms"."""
    cvae_fraction: float | None = setting(None, gt=0, le=1, legacy=None)
    """K as a fraction of the run's updates (the trainer tells the agent how many it plans; A2PO,
    offline, freezes at 20%); None: K is `cvae_updates`."""
    zeta_value: Literal["policy", "behaviour"] = setting("behaviour", legacy="policy")
    """The V of zeta = tanh(Q(s, a) - V(s)): "policy", the soft V of J_V (the paper's; it carries
    the entropy bonus, so zeta sits near -0.9 while alpha is large), or "behaviour", a second V
    head regressed on the buffer's TD targets (A2PO's), so that zeta is the buffer action's
    advantage over the buffer's own and spans [-1, 1] (beyond the paper)."""
    residual: float = setting(0.7, ge=0, le=2, legacy=0.0)
    """A bounded residual actor (BCQ's perturbation model, beyond the paper): the actor also
    picks r in [-phi, phi]^a per UAV, added to the decoded action (`residual_space`), so the Q
    gradient and the entropy act on the executed action while the CVAE proposes it.  phi grows
    from 0 to `residual` over the CVAE's K updates.  0: no residual (the paper).  0.7 inside the
    tanh reaches the jammers' best power from where the decoder leaves them (docs/MODEL.md,
    "Algorithms"; benchmarks/README.md, "A residual that reaches the jammers' best power")."""
    residual_space: Literal["action", "pre-tanh"] = setting("pre-tanh", legacy="action")
    """Where the residual is added: "action", to the decoded action, clipped to [-1, 1] (BCQ's);
    "pre-tanh", inside the decoder's tanh, a = tanh(u + phi r) with u the decoder's pre-tanh
    output, so that near a bound it moves the action by a factor, not a step, and never onto the
    bound.  The total reward falls off a cliff at a jammer's power 0 (p = -1), right beside its
    best power, and in action units the residual clips the jammer silent (docs/MODEL.md,
    "Algorithms"; measured in benchmarks/README.md, "Why the residual silenced the jammer")."""


def _fixed_use_cvae(config):
    """`use_cvae` at any value but its class's is refused, never obeyed: the algorithm decides."""
    fixed = type(config).use_cvae
    if config.use_cvae != fixed:
        yield "use_cvae", config.use_cvae, (f"fixed to {str(fixed).lower()} in {type(config).__name__}: "
                                            "choose the algorithm instead (sac-cvae or sac)")


CROSS_CHECKS.update({SACConfig: _fixed_use_cvae, SACCVAEConfig: _fixed_use_cvae})


class SAC(ActorCritic):
    """Centralised critics, one actor per `ActorSpec`."""

    config_class = SACConfig

    def __init__(self, state_dim, actor_specs, config=None, device="cpu"):
        config = config or self.config_class()
        if config.use_cvae != self.config_class.use_cvae:
            raise ValueError(f"{type(self).__name__} takes a {self.config_class.__name__} (use_cvae "
                             f"{self.config_class.use_cvae}), got a {type(config).__name__} with use_cvae {config.use_cvae}")
        super().__init__(actor_specs, config)
        self.state_dim = state_dim
        self.value = mlp(state_dim, 1, config.hidden, config.critic_layer_norm)
        self.value_target = copy.deepcopy(self.value).requires_grad_(False)
        self.q = QEnsemble(state_dim, self.action_dim, config.hidden, n=2, layer_norm=config.critic_layer_norm)
        sampled = self._build_policy()
        self.target_entropy = config.target_entropy_per_dim * len(self.actor_specs) * sampled
        self.log_alpha = nn.Parameter(torch.tensor(float(torch.log(torch.tensor(config.initial_alpha)))))
        networks = [p for m in self._learners() for p in m.parameters()]
        alpha_lr = self._temperature_lr()
        groups = networks + [self.log_alpha] if alpha_lr is None else \
            [{"params": networks}, {"params": [self.log_alpha], "lr": alpha_lr}]
        self._finish(groups, device, config.lr)

    def _temperature_lr(self):
        """The temperature's own learning rate, or None for the networks' (SAC: `lr`'s)."""
        return None

    def _temperature_floor(self):
        """The least alpha may fall to (SAC: 0, none)."""
        return 0.0

    def _build_policy(self):
        """The actors, a ~ pi(. | x); returns the width per actor of what they sample (the target entropy's)."""
        self.actor = SquashedGaussian(self.input_width, self.member_action_dim, self.config.hidden,
                                      n=self.n_networks, members=self.members)
        return self.member_action_dim

    def _learners(self):
        """The networks the optimiser moves, in its order (a checkpoint keeps its state by position)."""
        return [self.value, self.q, self.actor]

    # --- acting ---------------------------------------------------------------
    def _actors(self, x, deterministic=False):
        """Every actor's action a ~ pi(. | x) and its log-density."""
        return self.actor(x, deterministic)

    # --- learning -------------------------------------------------------------
    @property
    def alpha(self):
        return self.log_alpha.exp()

    def update(self, batch):
        """One gradient step of every network on a minibatch (Algorithm 1's inner loop).

        batch: dict with 'state', 'next_state' [B, Ds], 'action' [B, A], 'reward',
        'done' [B], and the actors' inputs (each agent's observation under its name).
        Every loss is built from one forward pass and the sum of them back-propagated
        once: the losses reach disjoint parameters (the actor's sees the critics and
        decoders frozen), so this is the same step as one backward per loss.
        """
        cfg = self.config
        state = batch["state"]
        x = self.stack_inputs(batch)
        alpha = self.alpha.detach()

        value = self.value(state).squeeze(-1)
        q_buffer = self.q(state, batch["action"])
        q_target = self._td_target(batch)
        losses, q_new, log_prob, stats, _ = self._policy_losses(batch, x, value, q_buffer, alpha, q_target)

        # J_V (Eq. 22): V(s) towards E_{a ~ pi}[min Q(s, a) - alpha log pi]
        value_loss = 0.5 * ((value - (q_new - alpha * log_prob).detach()) ** 2).mean()
        # J_Q (Eq. 23): the soft Bellman residual of both Q networks
        q_loss = 0.5 * ((q_buffer - q_target) ** 2).mean(-1).sum()
        alpha_loss = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()

        self.optimizer.zero_grad(set_to_none=True)
        (value_loss + q_loss + alpha_loss + sum(losses.values())).backward()
        self.optimizer.step()
        floor = self._temperature_floor()
        if floor:
            with torch.no_grad():
                self.log_alpha.clamp_(min=math.log(floor))
        soft_update(self.value_target, self.value, cfg.tau)
        self.updates += 1
        stats.update(value_loss=value_loss.item(), q_loss=q_loss.item(), actor_loss=losses["actor_loss"].item(),
                     alpha=alpha.item(), entropy=-log_prob.mean().item())
        return stats

    @torch.no_grad()
    def _td_target(self, batch):
        """Q_hat = r + gamma V_target(s') (Eq. 23) [B]."""
        return batch["reward"] + self.config.gamma * (1.0 - batch["done"]) * \
            self.value_target(batch["next_state"]).squeeze(-1)

    def _policy_losses(self, batch, x, value, q_buffer, alpha, q_target=None):
        """The policy's losses by name ('actor_loss': J_pi), and from the same sample what J_V and
        the temperature need: min Q(s, a ~ pi) and the summed log pi [B]; its statistics; and
        what `diagnostics` reads: the actor loss's terms per sample, and zeta where there is one.
        `q_target`: the batch's TD targets where the caller has them (SAC-CVAE's behaviour value
        regresses on them; computed if not given)."""
        with frozen(self.q):  # the actor's loss moves the actor only
            # a ~ pi(.|s)
            actions, log_prob = self._actors(x)
            q_new = self.q(batch["state"], self.joint_action(actions)).min(0).values
        log_prob = log_prob.sum(0)
        # J_pi (Eq. 24): alpha log pi(f(eps; s) | s) - Q(s, f(eps; s))
        terms = {"entropy": alpha * log_prob, "q": -q_new}
        return {"actor_loss": (terms["entropy"] + terms["q"]).mean()}, q_new, log_prob, {}, {"terms": terms}

    def diagnostics(self, batch):
        """What a periodic evaluation records of the policy's learning, on a replay `batch`, beside
        the entropy and temperature `update` reports: the entropy's target, and the norm of the
        gradient each term of the actor's loss puts on the actors' weights (``actor_grad_<term>``:
        whether the Q term, the behaviour regulariser or the entropy steers them), with zeta's
        10th, 50th and 90th percentiles where there is a zeta.  It draws from a forked random
        stream and moves nothing, so a run with it trains as one without."""
        devices = [self.device] if self.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            x = self.stack_inputs(batch)
            value = self.value(batch["state"]).squeeze(-1)
            q_buffer = self.q(batch["state"], batch["action"])
            _, _, _, _, extras = self._policy_losses(batch, x, value, q_buffer, self.alpha.detach())
            weights = [p for p in self.actor.parameters() if p.requires_grad]
            out = {"target_entropy": float(self.target_entropy)}  # beside the entropy and alpha of `update`
            for name, term in extras["terms"].items():
                grads = torch.autograd.grad(term.mean(), weights, retain_graph=True, allow_unused=True)
                out[f"actor_grad_{name}"] = float(torch.sqrt(sum((g ** 2).sum() for g in grads if g is not None)))
            if extras.get("zeta") is not None:
                quantiles = torch.quantile(extras["zeta"].flatten(), torch.tensor([0.1, 0.5, 0.9], device=self.device))
                out.update({f"zeta_p{p}": q.item() for p, q in zip((10, 50, 90), quantiles)})
        return out


class SACCVAE(SAC):
    """SAC whose actors pick latents, one advantage-conditioned CVAE per `ActorSpec` decoding them."""

    config_class = SACCVAEConfig

    def _build_policy(self):
        """The CVAEs, then actors reading c = x || zeta (Eq. 25) that pick their latents (and, with
        a residual, r on [-1, 1]^a, scaled by `residual_range`); returns the width they sample."""
        cfg, a = self.config, self.member_action_dim
        n = {"n": self.n_networks, "members": self.members}
        latent = cfg.latent_per_action * a
        self.cvae = CVAE(a, self.input_width + 1, latent, cfg.cvae_hidden, **n)
        if cfg.zeta_value == "behaviour":
            self.behaviour_value = mlp(self.state_dim, 1, cfg.hidden, cfg.critic_layer_norm)
        if cfg.residual == 0:
            self.actor = SquashedGaussian(self.input_width + 1, latent, cfg.hidden, scale=cfg.latent_scale, **n)
            return latent
        scale = [cfg.latent_scale] * latent + [1.0] * a
        self.actor = SquashedGaussian(self.input_width + 1, latent + a, cfg.hidden, scale=scale, **n)
        return latent + a

    def _learners(self):
        behaviour = [self.behaviour_value] if self.config.zeta_value == "behaviour" else []
        return [*super()._learners(), self.cvae, *behaviour]  # a CVAE past its K updates: no gradient

    def _temperature_lr(self):
        return self.config.alpha_lr

    def _temperature_floor(self):
        return self.config.alpha_min

    @property
    def cvae_updates(self):
        """K of Algorithm 2: `cvae_fraction` of the run's planned updates, else `cvae_updates`."""
        cfg = self.config
        if cfg.cvae_fraction is None or self.planned_updates is None:
            return cfg.cvae_updates
        return int(cfg.cvae_fraction * self.planned_updates)

    @property
    def residual_range(self):
        """phi: the residual's bound, growing from 0 to `residual` over the CVAE's K updates (the
        residual moves the action only as far as the critics have had time to be trusted)."""
        k = self.cvae_updates
        return self.config.residual * (1.0 if k == 0 else min(1.0, self.updates / k))

    # --- acting ---------------------------------------------------------------
    def _condition(self, x, zeta):
        """c = x || zeta (Eq. 25) for every actor: x [n, B, W], zeta [B, 1] -> [n, B, W + 1]."""
        return torch.cat([x, zeta.unsqueeze(0).expand(x.shape[0], -1, -1)], dim=-1)

    def _actors(self, x, deterministic=False, zeta=None, decoder_only=False):
        """z ~ pi(. | c) with c = x || zeta (zeta* = 1 unless given), a = decoder(z, c), the density the latent's.
        `decoder_only`: the actor switched off, z = 0 (the prior's mean), no density: what the CVAE
        alone proposes, so that evaluating both says what the actor adds."""
        if zeta is None:
            zeta = torch.full((x.shape[1], 1), self.config.zeta_star, device=x.device)
        c = self._condition(x, zeta)
        width = self.config.latent_per_action * self.member_action_dim
        if decoder_only:
            return self.cvae.decode(c.new_zeros(*c.shape[:2], width), c), None
        sample, log_prob = self.actor(c, deterministic)
        latent, residual = sample[..., :width], self.residual_range * sample[..., width:]
        if self.config.residual == 0:
            return self.cvae.decode(latent, c), log_prob
        if self.config.residual_space == "pre-tanh":  # a = tanh(u + phi r)
            return self.cvae.decode(latent, c, shift=residual), log_prob
        # a = clip(decoded + phi r, -1, 1): BCQ's perturbation
        return (self.cvae.decode(latent, c) + residual).clamp(-1.0, 1.0), log_prob

    # --- learning -------------------------------------------------------------
    def _policy_losses(self, batch, x, value, q_buffer, alpha, q_target=None):
        """The refined J_pi and, for the first K updates, J_C (Algorithm 2), with the batch's mean
        condition and behaviour-cloning term (what the refined J_pi saw) among the statistics."""
        cfg, action = self.config, batch["action"]
        losses = {}
        if cfg.zeta_value == "behaviour":  # V_b(s) -> the buffer's TD target r + gamma V_target(s'), as Q(s, a)
            behaviour = self.behaviour_value(batch["state"]).squeeze(-1)
            target = self._td_target(batch) if q_target is None else q_target  # `update` has it already
            losses["behaviour_value_loss"] = 0.5 * ((behaviour - target) ** 2).mean()
            value = behaviour
        with torch.no_grad():
            # zeta = tanh(Q(s, a) - V(s)) (Eq. 26), from the centralised critics
            zeta = torch.tanh(q_buffer.min(0).values - value).unsqueeze(-1)
        with frozen(self.q, self.cvae):  # the actor's loss moves the actor only
            # a*: z* ~ pi(.|c*) with c* = s || zeta*, and a_zeta: z ~ pi(.|s || zeta), both decoded,
            # in one pass over the batch twice
            n_batch = len(action)
            both, log_prob = self._actors(torch.cat([x, x], dim=1),
                                          zeta=torch.cat([torch.full_like(zeta, cfg.zeta_star), zeta]))
            new_action, conditioned_action = (self.joint_action(a) for a in both.split(n_batch, dim=1))
            q_new = self.q(batch["state"], new_action).min(0).values
        log_prob = log_prob[:, :n_batch].sum(0)
        # refined J_pi (Eq. 29): -lambda Q(s, a*_zeta) + ||a - a_zeta||^2 + alpha log pi(z* | c*)
        # with lambda = q_scale / mean |Q| (A2PO), on the Q less the entropy bonus the soft critic
        # adds: sum_k gamma^k alpha H = gamma alpha H / (1 - gamma) at the batch's entropy H
        bonus = cfg.gamma * alpha * -log_prob.mean().detach() / (1 - cfg.gamma) if cfg.lambda_without_bonus else 0.0
        scale = cfg.q_scale / (q_new - bonus).abs().mean().detach().clamp_min(1e-6) if cfg.q_normalised \
            else cfg.q_scale
        squared = (action - conditioned_action) ** 2
        regulariser = squared.mean(-1) if cfg.regulariser == "mean" else squared.sum(-1)
        terms = {"q": -scale * q_new, "regulariser": regulariser, "entropy": alpha * log_prob}
        losses["actor_loss"] = (terms["q"] + terms["regulariser"] + terms["entropy"]).mean()
        stats = {}
        if self.updates < self.cvae_updates:
            # J_C (Eq. 27): summed over the actors' CVAEs, each on c = its own input || zeta
            reconstruction, kl = self.cvae.terms(self.split_action(action), self._condition(x, zeta))
            losses["cvae_loss"] = reconstruction + cfg.kl_weight * kl
            stats.update(cvae_loss=losses["cvae_loss"].item(), reconstruction=reconstruction.item(), cvae_kl=kl.item())
        stats.update({k: v.item() for k, v in losses.items() if k == "behaviour_value_loss"},
                     zeta=zeta.mean().item(), regulariser=regulariser.mean().item(), q_weight=float(scale))
        if cfg.residual > 0:
            stats["residual_range"] = self.residual_range
        return losses, q_new, log_prob, stats, {"terms": terms, "zeta": zeta}


__all__ = ["SAC", "SACCVAE", "SACCVAEConfig", "SACConfig"]
