"""The seed table: every random stream of a run, named, with its spawn key under the scenario seed.

Stream ``name`` is ``SeedSequence(entropy=seed, spawn_key=(STREAMS[name],))``; distinct keys make the streams
independent, so adding a stream (or an extension drawing more numbers) never shifts another one. Add new
streams here (never reuse a key); the numbers of the existing ones are fixed so that a seed keeps giving the
same run.
"""

from __future__ import annotations

import numpy as np

#: stream name -> spawn key
STREAMS: dict[str, int] = {
    "wind": 0,  # turbulence of the wind model
    "logistics": 3,  # mission generator (pads, weights, intervals)
    "network": 5,  # simulated network: backoff, loss, shadowing
    "medium": 6,  # emulated medium: backoff, loss
    "navigation": 7,  # IMU, GNSS, barometer, magnetometer noise and biases
    "lidar": 103,  # LiDAR range noise
}


def seed_sequence(seed: int, stream: str) -> np.random.SeedSequence:
    """The seed sequence of ``stream`` for scenario seed ``seed`` (KeyError for an unknown stream)."""
    if stream not in STREAMS:
        raise KeyError(
            f"no random stream {stream!r}; add it to skyemu.sim.seeds.STREAMS ({', '.join(STREAMS)})"
        )
    return np.random.SeedSequence(entropy=seed, spawn_key=(STREAMS[stream],))
