"""Simulated network mode: discrete-event datagrams in simulation time over the channel model.

* :mod:`.network` — :class:`SimNetwork` (a :class:`~skyemu.net.transport.Transport`): link tables every
  network tick, association / handover, hop-by-hop delivery with queueing, airtime, retries and PER draws;
* :mod:`.extension` — the run extension ``network`` (stage, outputs, summary, ``sim.network``,
  ``sim.mission_link``).

:mod:`.network` imports NumPy and the channel library only; :mod:`.extension` is the one place that knows
the simulation.
"""

from skyemu.net.simnet.network import NetParams, SimNetwork

__all__ = ["NetParams", "SimNetwork"]
