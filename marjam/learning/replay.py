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

    @staticmethod
    def bytes_needed(capacity, dims, action_dim):
        """Bytes a buffer of `capacity` transitions allocates (float32: both vectors of every key,
        the joint action, the reward and the done flag)."""
        return 4 * int(capacity) * (2 * sum(dims.values()) + action_dim + 2)

    @property
    def nbytes(self):
        """Bytes the filled part takes (what `state_dict` holds)."""
        per = sum(v.element_size() * v[0].numel() for v in (*self.now.values(), *self.next.values()))
        return self.size * (per + (self.action[0].numel() + 2) * self.action.element_size())

    def state_dict(self):
        """The filled transitions (oldest slot first as stored), the write position and the
        sampling generator: with `load_state_dict`, the same minibatches follow."""
        n = self.size
        return {"now": {k: v[:n] for k, v in self.now.items()}, "next": {k: v[:n] for k, v in self.next.items()},
                "action": self.action[:n], "reward": self.reward[:n], "done": self.done[:n],
                "size": n, "position": self.position, "capacity": self.capacity,
                "generator": self.generator.get_state()}

    def load_state_dict(self, state):
        if state["capacity"] != self.capacity or set(state["now"]) != set(self.now):
            raise ValueError(f"replay buffer of capacity {state['capacity']} with inputs {sorted(state['now'])}, "
                             f"expected capacity {self.capacity} with {sorted(self.now)}")
        n = int(state["size"])
        for mine, saved in ((self.now, state["now"]), (self.next, state["next"])):
            for k in mine:
                mine[k][:n] = saved[k].to(self.device)
        for name in ("action", "reward", "done"):
            getattr(self, name)[:n] = state[name].to(self.device)
        self.size, self.position = n, int(state["position"])
        self.generator.set_state(state["generator"])

    def sample(self, batch_size):
        """A uniform minibatch: {key: [b, d]} now, {'next_' + key: ...}, 'action', 'reward', 'done'."""
        index = torch.randint(0, self.size, (batch_size,), generator=self.generator).to(self.device)
        batch = {k: v[index] for k, v in self.now.items()}
        batch.update((f"next_{k}", v[index]) for k, v in self.next.items())
        batch.update(action=self.action[index], reward=self.reward[index], done=self.done[index])
        return batch
