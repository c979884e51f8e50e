"""Run: WorldState arrays, the tick pipeline, clocks (fast / real time), recorder, contacts, ledger; the
run folder (lock, status, recovery: ``runfolder``), crash-safe files (``durable``), the non-finite guard
(``guard``), signal handling (``signals``) and the fused tick (``fused``: adjacent core slots in one compiled
call).

May import scenario, model, dynamics, control, sensors, behaviors, net; never viewer or cli.

Layer: may import analysis, behaviors, control, dynamics, ext, frames, model, net, provenance, scenario,
sensors.
"""

from skyemu.sim.simulation import Simulation, Stage
from skyemu.sim.state import WorldState

__all__ = ["Simulation", "Stage", "WorldState"]
