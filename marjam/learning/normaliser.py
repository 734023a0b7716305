"""Running mean and variance of network inputs (as Stable-Baselines3's VecNormalize keeps them)."""

import torch


class RunningNormaliser:
    """Normalises vectors by running statistics gathered from training data; frozen when not updated."""

    def __init__(self, dim, clip=10.0, epsilon=1e-8):
        self.mean = torch.zeros(dim, dtype=torch.float64)
        self.var = torch.ones(dim, dtype=torch.float64)
        self.count = epsilon
        self.clip = clip
        self.epsilon = epsilon

    def update(self, batch):
        """Fold a batch [B, dim] into the statistics (Chan et al.'s parallel variance)."""
        batch = torch.as_tensor(batch, dtype=torch.float64).reshape(-1, self.mean.shape[0])
        n = batch.shape[0]
        batch_mean, batch_var = batch.mean(0), batch.var(0, unbiased=False)
        total = self.count + n
        delta = batch_mean - self.mean
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + batch_var * n + delta ** 2 * self.count * n / total) / total
        self.count = total

    def __call__(self, x):
        """(x - mean) / std, clipped to [-clip, clip], in x's dtype and device."""
        mean = self.mean.to(x.device, x.dtype)
        std = (self.var + self.epsilon).sqrt().to(x.device, x.dtype)
        return ((x - mean) / std).clamp(-self.clip, self.clip)

    def state_dict(self):
        return {"mean": self.mean, "var": self.var, "count": self.count, "clip": self.clip}

    def state_problem(self, state):
        """What is wrong with `state` (a `state_dict` read back from a file) for this normaliser,
        or None: ``mean`` and ``var`` float64 vectors of its dimension, finite, the variance
        positive (the running variance starts at 1 with weight epsilon, so it never reaches 0: a
        zero or negative one was not computed here, and its square root would give NaNs), the
        count and clip finite and positive."""
        import math

        if not isinstance(state, dict) or any(k not in state for k in ("mean", "var", "count", "clip")):
            return "expected a mapping with mean, var, count and clip"
        for key in ("mean", "var"):
            value = state[key]
            if not isinstance(value, torch.Tensor):
                return f"{key}: expected a tensor, got {type(value).__name__}"
            if tuple(value.shape) != tuple(self.mean.shape) or value.dtype != self.mean.dtype:
                return (f"{key}: shape {tuple(value.shape)}, dtype {value.dtype}; the network expects shape "
                        f"{tuple(self.mean.shape)}, dtype {self.mean.dtype}")
            if not bool(torch.isfinite(value).all()):
                return f"{key}: holds NaN or infinite values"
        if not bool((state["var"] > 0).all()):
            return f"var: holds a variance <= 0 ({float(state['var'].min()):g}): a variance is positive"
        for key in ("count", "clip"):
            value = state[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                return f"{key}: {value!r}: expected a finite number > 0"
        return None

    def load_state_dict(self, state):
        self.mean, self.var = state["mean"].clone(), state["var"].clone()
        self.count, self.clip = state["count"], state["clip"]
