"""mpe2's contact forces of a world step, computed for all entity pairs at once.

mpe2's ``World.apply_environment_force`` calls ``get_collision_force`` once per pair of entities
(15 pairs in spread and in Tag), each a handful of numpy calls on 2-vectors; in the paper's Tag
that was the largest single cost of an env step. ``contact_forces`` does the same arithmetic on
all colliding pairs as arrays, operation for operation in mpe2's order, then adds each pair's
forces to the entities' forces in mpe2's pair order, so every force is bit-identical to mpe2's.
"""
from __future__ import annotations

import functools
from typing import Any

import numpy as np


def colliding_pairs(world: Any) -> list[tuple[int, int]]:
    """The entity index pairs (a, b), a < b, that both collide, in mpe2's loop order.

    ``collide`` is set when an mpe2 world is made and never changed, so an env computes this once.
    """
    entities = world.entities
    n = len(entities)
    return [(a, b) for a in range(n) if entities[a].collide for b in range(a + 1, n) if entities[b].collide]


def contact_forces(world: Any, pairs: list[tuple[int, int]], p_force: list[Any]) -> list[Any]:
    """``World.apply_environment_force`` of mpe2, vectorised over the colliding ``pairs``.

    ``p_force`` [n_entities] holds each entity's force so far (an array [dim_p], or None); every
    movable entity of a colliding pair gets the pair's soft contact force added, as in mpe2:
    ``contact_force * delta / dist * logaddexp(0, -(dist - dist_min) / margin) * margin``.
    """
    if not pairs:
        return p_force
    entities = world.entities
    first, second = np.array(pairs).T
    pos = np.array([e.state.p_pos for e in entities])
    size = np.array([e.size for e in entities])
    delta = pos[first] - pos[second]  # [pairs, dim_p]
    dist = np.sqrt(np.sum(np.square(delta), axis=1))
    dist_min = size[first] + size[second]
    margin = world.contact_margin
    penetration = np.logaddexp(0, -(dist - dist_min) / margin) * margin
    force = world.contact_force * delta / dist[:, None] * penetration[:, None]
    movable = [e.movable for e in entities]
    for (a, b), f in zip(pairs, force):
        if movable[a]:
            p_force[a] = f + (0.0 if p_force[a] is None else p_force[a])
        if movable[b]:
            p_force[b] = -f + (0.0 if p_force[b] is None else p_force[b])
    return p_force


class VectorisedContactForces:
    """Put before ``mpe2``'s ``SimpleEnv`` (or a subclass) in the bases: the env's world computes
    its contact forces with ``contact_forces``; everything else about the world is mpe2's."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.world.apply_environment_force = functools.partial(contact_forces, self.world, colliding_pairs(self.world))
