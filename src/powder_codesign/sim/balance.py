"""The analytical balance under the vial (high fidelity): first-order settling towards the mass in the
vial, readability and noise (Sartorius Entris II class)."""

from __future__ import annotations

import numpy as np


class BalanceModel:
    """Reading R(t) = Σ_k m_k (1 − e^(−(t − t_k)/τ)) over masses m_k landed at t_k, plus noise, rounded."""

    def __init__(self, tau: float, readability: float, noise: float, rng: np.random.Generator):
        self.tau, self.readability, self.noise = tau, readability, noise
        self.rng = rng
        self.times: list[float] = []
        self.masses: list[float] = []

    def add(self, times: np.ndarray, masses: np.ndarray) -> None:
        self.times.extend(np.asarray(times, float).tolist())
        self.masses.extend(np.asarray(masses, float).tolist())

    def mass_at(self, t: float) -> float:
        """Mass in the vial at time *t* (mg)."""
        times, masses = np.asarray(self.times), np.asarray(self.masses)
        return float(masses[times <= t].sum()) if len(times) else 0.0

    def response(self, t: float) -> float:
        """Noise-free filtered reading at time *t* (mg)."""
        if not self.times:
            return 0.0
        times, masses = np.asarray(self.times), np.asarray(self.masses)
        landed = times <= t
        return float(np.sum(masses[landed] * (1.0 - np.exp(-(t - times[landed]) / self.tau))))

    def settle_time(self, t: float, tolerance: float) -> float:
        """Time after *t* until the response is within *tolerance* mg of the landed mass."""
        remaining = self.mass_at(t) - self.response(t)
        if remaining <= tolerance:
            return 0.0
        return float(self.tau * np.log(remaining / tolerance))

    def read(self, t: float) -> float:
        """Displayed reading at time *t*: response + Gaussian noise, rounded to the readability."""
        value = self.response(t) + self.rng.normal(0.0, self.noise)
        return round(value / self.readability) * self.readability
