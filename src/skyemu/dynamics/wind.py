"""Wind: a constant field plus first-order Gauss–Markov gusts per vehicle (Dryden-like spectrum)."""

from __future__ import annotations

import math

import numpy as np


class Wind:
    """Air velocity at each drone, ENU m/s.

    The gust of each drone follows w ← w·e^{−dt/T} + σ·√(1 − e^{−2dt/T})·N(0, 1) per axis, a stationary
    process with standard deviation σ (``intensity``) and correlation time T (``timeScale``).
    """

    def __init__(
        self, n: int, mean: tuple[float, float, float], sigma: float, tau: float, rng: np.random.Generator
    ):
        self.mean = np.asarray(mean, dtype=float)
        self.sigma = float(sigma)
        self.tau = float(tau)
        self.rng = rng
        self.gust = self.sigma * rng.standard_normal((n, 3)) if self.sigma > 0 else np.zeros((n, 3))
        self.air_w = self.mean + self.gust  #: (N, 3) m/s

    def step(self, dt: float) -> None:
        """Advance the gusts by ``dt`` seconds (no-op without turbulence)."""
        if self.sigma <= 0:
            return
        a = math.exp(-dt / self.tau)
        self.gust *= a
        self.gust += self.sigma * math.sqrt(1 - a * a) * self.rng.standard_normal(self.gust.shape)
        np.add(self.mean, self.gust, out=self.air_w)
