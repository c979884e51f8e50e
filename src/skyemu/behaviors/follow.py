"""``DronePIDControlled``: the drone's cascaded controller chases its target (which others may move)."""

from __future__ import annotations

from skyemu.behaviors.base import Behavior
from skyemu.behaviors.registry import register


@register("DronePIDControlled", description="cascaded controller chasing the target")
class TargetFollowing(Behavior):
    """Enables the controller of its drones; the target stays where it is unless another behaviour (or the
    viewer's keyboard / gizmo, or Python code writing ``sim.state.target``) moves it."""

    moves_target = False

    def start(self) -> None:
        drones = self.idx[self.idx < self.sim.model.n_drones]
        self.sim.state.controlled[drones] = True
