"""Behaviour base class: acts on a group of vehicles at the behaviour rate by moving their targets."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from skyemu.scenario.scripts import params_model

if TYPE_CHECKING:
    from skyemu.scenario.schema import CarPlayer, DronePlayer
    from skyemu.sim.simulation import Simulation


class Behavior:
    """One instance per (behaviour name, player group).

    Attributes:
        sim: the simulation (read ``sim.state``, write ``sim.state.target[idx]``, call ``sim.set_task``).
        idx: (K,) vehicle indices this instance drives.
        player: the group's scenario entry (parameters under ``player.behaviorParams``).
    """

    name: ClassVar[str] = "Behavior"
    #: Behaviours that drive targets claim them; two claiming behaviours on one group is a scenario error.
    moves_target: ClassVar[bool] = True

    def __init__(
        self, sim: Simulation, idx: np.ndarray, player: DronePlayer | CarPlayer, script: str | None = None
    ) -> None:
        self.sim = sim
        self.idx = np.asarray(idx, dtype=np.int64)
        self.player = player
        self.script = script or self.name
        model = params_model(self.script)
        #: the validated ``behaviorParams.<script>`` entry (None when the behaviour takes no parameters)
        self.params: Any = (
            model.model_validate(player.behaviorParams.get(self.script, {})) if model is not None else None
        )

    def start(self) -> None:
        """Called once before the first tick."""

    def update(self, t: float, dt: float) -> None:
        """Called every behaviour tick at simulation time ``t`` (s) with period ``dt`` (s)."""
