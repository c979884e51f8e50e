"""Sensors: batched ray casting (:mod:`~skyemu.sensors.raycast`), LiDAR (:mod:`~skyemu.sensors.lidar`), depth
camera (:mod:`~skyemu.sensors.camera`) and the run extension that adds their stages
(:mod:`~skyemu.sensors.extension`).

May import mujoco, numba, numpy, pyarrow, Pillow, :mod:`skyemu.scenario` and :mod:`skyemu.model`; the
extension module also imports :mod:`skyemu.sim` (extensions / errors). Nothing here imports behaviours,
the network, the viewer or the CLI. Behaviours reach the sensors of a run through
:func:`skyemu.sensors.extension.sensors_of`.

Layer: may import ext, model, scenario, frames.
"""
