"""The replay buffer of the centralised trainer: global states, per-agent inputs, joint actions, rewards."""

import numpy as np
import torch


class ReplayBuffer:
    """A ring buffer of transitions, preallocated on the training device.

    Each transition holds, for every key of `dims` (the global ``state`` and each
    actor's input), the vector now and after the step, plus the joint action,
    the shared reward and whether the episode ended.
    """

    def __init__(self, capacity, dims, action_dim, device="cpu", seed=0):
        self.capacity, self.device = int(capacity), torch.device(device)
        self.now = {k: torch.zeros(self.capacity, d, device=self.device) for k, d in dims.items()}
        self.next = {k: torch.zeros(self.capacity, d, device=self.device) for k, d in dims.items()}
        self.action = torch.zeros(self.capacity, action_dim, device=self.device)
        self.reward = torch.zeros(self.capacity, device=self.device)
        self.done = torch.zeros(self.capacity, device=self.device)
        self.size, self.position = 0, 0
        self.generator = torch.Generator(device="cpu").manual_seed(seed)

    def add(self, now, action, reward, next_, done):
        """Append a batch of B transitions (numpy arrays or tensors with a leading B axis)."""
        n = len(reward)
        index = (self.position + torch.arange(n)) % self.capacity
        index = index.to(self.device)
        for k in self.now:
            self.now[k][index] = torch.as_tensor(np.asarray(now[k]), dtype=torch.float32, device=self.device)
            self.next[k][index] = torch.as_tensor(np.asarray(next_[k]), dtype=torch.float32, device=self.device)
        self.action[index] = torch.as_tensor(np.asarray(action), dtype=torch.float32, device=self.device)
        self.reward[index] = torch.as_tensor(np.asarray(reward), dtype=torch.float32, device=self.device)
        self.done[index] = torch.as_tensor(np.asarray(done), dtype=torch.float32, device=self.device)
        self.position = (self.position + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size):
        """A uniform minibatch: {key: [b, d]} now, {'next_' + key: ...}, 'action', 'reward', 'done'."""
        index = torch.randint(0, self.size, (batch_size,), generator=self.generator).to(self.device)
        batch = {k: v[index] for k, v in self.now.items()}
        batch.update((f"next_{k}", v[index]) for k, v in self.next.items())
        batch.update(action=self.action[index], reward=self.reward[index], done=self.done[index])
        return batch
