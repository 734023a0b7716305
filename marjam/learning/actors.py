"""Actor layouts: which input each actor reads and which slice of the joint action it outputs.

Critics are centralised in every algorithm (they read the global state and the
joint action of all UAVs); the actors are described by `ActorSpec`s.  In the
``per-agent`` layout each UAV's actor reads only its own observation, so the
trained team can act decentralised; in the ``joint`` layout (the paper's) one
actor reads the global state and outputs every UAV's action; in the ``shared-jammers`` layout
Alice's actor is her own and the jammers' is one network, run on each jammer's observation with
that jammer's one-hot index appended (its Eve assignment: jammer j guards Eve j mod M), so every
jammer's experience trains the one policy they all use, and the team still acts decentralised.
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
    network: int | None = None
    """Which network of the actor ensemble it runs on; None: its own (its position)."""
    identity: tuple[float, ...] = ()
    """Constant features appended to its input (a shared network's jammer index, one-hot)."""


def per_agent_specs(observation_dims):
    """`per-agent` layout: each UAV's actor on its own observation; {agent: obs dim}, in UAV order."""
    return [ActorSpec(agent, agent, dim, 4 * u, 4) for u, (agent, dim) in enumerate(observation_dims.items())]


def joint_specs(state_dim, n_uavs):
    """`joint` layout (the paper's): one actor on the global state outputs every UAV's action."""
    return [ActorSpec("joint", "state", state_dim, 0, 4 * n_uavs)]


def shared_jammer_specs(observation_dims):
    """`shared-jammers` layout: Alice's actor on her observation; one network for every jammer, on its
    observation and its one-hot index.  {agent: obs dim}, Alice first."""
    (alice, alice_dim), *jammers = observation_dims.items()
    n = len(jammers)
    specs = [ActorSpec(alice, alice, alice_dim, 0, 4, network=0, identity=(0.0,) * n)]
    for j, (agent, dim) in enumerate(jammers):
        one_hot = tuple(1.0 if k == j else 0.0 for k in range(n))
        specs.append(ActorSpec(agent, agent, dim, 4 * (1 + j), 4, network=1, identity=one_hot))
    return specs


def actor_specs(layout, dims, agents):
    """The specs of `layout` for network input sizes `dims` ({'state': Ds, agent: D}) and `agents`."""
    if layout == "per-agent":
        return per_agent_specs({a: dims[a] for a in agents})
    if layout == "joint":
        return joint_specs(dims["state"], len(agents))
    if layout == "shared-jammers":
        return shared_jammer_specs({a: dims[a] for a in agents})
    raise ValueError(f"actor layout must be one of {ACTOR_LAYOUTS}, got {layout!r}")
