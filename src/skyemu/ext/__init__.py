"""Extension contracts: what a run extension is, how it is found, and the protocols extensions share.

* :mod:`.base` — :class:`Extension` (the base class) and the factory registry;
* :mod:`.contracts` — small ``typing.Protocol`` s one extension implements and another looks up with
  ``sim.extension(Contract)``;
* :mod:`.errors` — :class:`SetupError` (a run cannot start as asked; exit status 2 in the CLI).

The bottom layer of the run machinery, so that sensors, behaviours, the network and the viewer can implement
and use contracts without importing the simulation: imports NumPy and the standard library only.

Layer: may import nothing.
"""

from skyemu.ext.base import Extension, register_extension
from skyemu.ext.errors import SetupError

__all__ = ["Extension", "SetupError", "register_extension"]
