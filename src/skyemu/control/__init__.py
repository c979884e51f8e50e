"""Control: batched cascaded multirotor controller and mixer (compiled kernels).

Imports model (constants layout), numpy and numba only; never sim, viewer or cli.
"""

from skyemu.control.multirotor import cascade, default_gains

__all__ = ["cascade", "default_gains"]
