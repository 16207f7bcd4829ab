"""Which learner, controller and agent can run together: each declares the kind it works with."""
from __future__ import annotations


def check_components_fit(mac: str, agent: str, learner: str) -> None:
    """Raise ValueError naming both config keys where the controller ``mac`` cannot drive the agent
    ``agent`` (their ``kind`` differs) or the learner cannot train that controller (its kind is not
    in the learner's ``controller_kinds``). Names must be registered (checked before this)."""
    from controllers import REGISTRY as macs
    from learners import REGISTRY as learners
    from modules.agents import REGISTRY as agents

    def named(registry: dict, kind: str) -> str:
        return ", ".join(sorted(name for name, cls in registry.items() if cls.kind == kind))

    mac_kind, agent_kind = macs[mac].kind, agents[agent].kind
    if mac_kind != agent_kind:
        raise ValueError(f"config keys 'mac' = '{mac}' and 'agent' = '{agent}' do not fit: {mac} drives "
                         f"'{mac_kind}' agents ({named(agents, mac_kind)}), {agent} is an '{agent_kind}' agent")
    kinds = learners[learner].controller_kinds
    if mac_kind not in kinds:
        fitting = ", ".join(sorted(name for name, cls in macs.items() if cls.kind in kinds))
        raise ValueError(f"config keys 'learner' = '{learner}' and 'mac' = '{mac}' do not fit: {learner} trains "
                         f"{' or '.join(repr(k) for k in kinds)} controllers ({fitting}), {mac} is an '{mac_kind}' one")
