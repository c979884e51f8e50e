"""Control: batched cascaded multirotor controller and mixer (compiled kernels).

Imports model (constants layout), dynamics.frames (kernel helpers), numpy and numba only, and the scenario
for its rule book (:mod:`skyemu.control.timestep_check`); never sim, viewer or cli. Car controllers live in
:mod:`skyemu.control.car`.

Layer: may import dynamics, model, scenario, frames.
"""

from skyemu.control.multirotor import cascade, default_gains

__all__ = ["cascade", "default_gains"]
