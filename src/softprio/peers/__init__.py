"""Peer controllers run on softprio's scenes for side-by-side measurements (``--method pink``).

A peer is chosen by method name like a tuner (:func:`softprio.tuners.make_tuner`): :data:`PEERS`
maps each peer method to its builder, :func:`make_peer` builds one. A builder takes the
scenario's (fixed-weight) controller and its world, and returns the peer, which ticks like a
softprio controller, with a note naming it (a run's ``meta.implementation``). The peers'
libraries are imported when a peer is built, not with this package.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from softprio.errors import ScenarioError

if TYPE_CHECKING:
    from softprio.controller import Controller, SoftPriorityController
    from softprio.sim.world import World


def _pink(base: SoftPriorityController, world: World) -> tuple[Controller, str]:
    from softprio.peers.pink_ik import PinkController

    peer = PinkController(base, world.scene(0.0))
    return peer, f"pink {peer.version}"


def _mink(base: SoftPriorityController, world: World) -> tuple[Controller, str]:
    from softprio.peers.mink_ik import MinkController

    peer = MinkController(base, world.scene(0.0), world)
    return peer, f"mink {peer.version}"


def _hqp(base: SoftPriorityController, world: World) -> tuple[Controller, str]:
    from softprio.peers.hqp import HierarchyController

    return HierarchyController(base, world.scene(0.0)), "hqp (lexicographic DAQP cascade)"


#: Peer method name → builder ``(controller, world) -> (peer, note)``.
PEERS: dict[str, Callable[[SoftPriorityController, World], tuple[Controller, str]]] = {
    "pink": _pink,
    "mink": _mink,
    "hqp": _hqp,
}


def make_peer(method: str, base: SoftPriorityController, world: World) -> tuple[Controller, str]:
    """The peer of method ``method`` (one of :data:`PEERS`) on the scenario's controller
    ``base`` and ``world``, and the note naming it."""
    if method not in PEERS:
        raise ScenarioError(f"unknown peer method {method!r}; choose {', '.join(PEERS)}")
    return PEERS[method](base, world)
