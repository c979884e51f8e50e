"""Simulated network mode: discrete-event datagrams in simulation time over the channel model.

* :mod:`.network` — :class:`SimNetwork` (a :class:`~skyemu.net.transport.Transport`): hop-by-hop delivery
  with queueing, airtime, retries and PER draws over the shared :class:`~skyemu.net.linkstate.LinkState`;
* :mod:`.extension` — the run extension ``network`` (the ``network`` slot, outputs, summary; contracts
  ``RadioView``, ``MissionLinkProvider``, ``CoverageProvider``).

:mod:`.network` imports NumPy and the channel library only; :mod:`.extension` is the one place that knows
the simulation.
"""

from skyemu.net.simnet.network import NetParams, SimNetwork

__all__ = ["NetParams", "SimNetwork"]
