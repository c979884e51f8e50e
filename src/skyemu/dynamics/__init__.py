"""Dynamics: batched rotor/aero forces, battery, wind (compiled NumPy kernels).

Imports model (constant layouts), numpy and numba only; never control, sim, viewer or cli.

Layer: may import model, scenario, frames.
"""
