"""Actor layouts: which input each actor reads and which slice of the joint action it outputs.

Critics are centralised in every algorithm (they read the global state and the
joint action of all UAVs); the actors are described by `ActorSpec`s.  In the
``per-agent`` layout each UAV's actor reads only its own observation, so the
trained team can act decentralised; in the ``joint`` layout (the paper's) one
actor reads the global state and outputs every UAV's action.
"""

from dataclasses import dataclass

from ..runs.settings import ACTOR_LAYOUTS  # noqa: F401  (the layouts this module builds)


@dataclass(frozen=True)
class ActorSpec:
    """One actor: the input it reads (an agent's observation or 'state') and the
    slice of the joint action it outputs."""

    name: str
    input_key: str
    input_dim: int
    action_start: int
    action_dim: int


def per_agent_specs(observation_dims):
    """`per-agent` layout: each UAV's actor on its own observation; {agent: obs dim}, in UAV order."""
    return [ActorSpec(agent, agent, dim, 4 * u, 4) for u, (agent, dim) in enumerate(observation_dims.items())]


def joint_specs(state_dim, n_uavs):
    """`joint` layout (the paper's): one actor on the global state outputs every UAV's action."""
    return [ActorSpec("joint", "state", state_dim, 0, 4 * n_uavs)]


def actor_specs(layout, dims, agents):
    """The specs of `layout` for network input sizes `dims` ({'state': Ds, agent: D}) and `agents`."""
    if layout == "per-agent":
        return per_agent_specs({a: dims[a] for a in agents})
    if layout == "joint":
        return joint_specs(dims["state"], len(agents))
    raise ValueError(f"actor layout must be one of {ACTOR_LAYOUTS}, got {layout!r}")
