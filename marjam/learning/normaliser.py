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

    def load_state_dict(self, state):
        self.mean, self.var = state["mean"].clone(), state["var"].clone()
        self.count, self.clip = state["count"], state["clip"]
