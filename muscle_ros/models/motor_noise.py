"""Signal-dependent motor noise (Harris & Wolpert 1998, Nature 394:780): the excitation u of
a muscle is multiplied by (1 + cv·z) each tick, z ~ N(0, 1), so the noise's SD grows in
proportion to the command. z of tick k is drawn from its own Philox generator keyed by
(seed, muscle stream, k), as the spike trains are (models/spikes.py): a step is a function
of (state, inputs, dt) alone, so stepped runs equal offline ones and a muscle's noise does
not depend on the other blocks. u stays clipped to [0, 1].

Units: u [1]; cv [1].
"""
from __future__ import annotations

import numpy as np

from .spikes import stream_id


class MotorNoise:
    def __init__(self, cv: float, seed: int, muscle: str):
        self.cv, self.seed = float(cv), int(seed)
        self.stream = stream_id(muscle, "motor_noise")

    def normal(self, tick: int) -> float:
        """z of ``tick`` [1], standard normal, keyed by (seed, muscle, tick)."""
        rng = np.random.Generator(np.random.Philox(np.random.SeedSequence(
            [self.seed, self.stream, int(tick)])))
        return float(rng.standard_normal())

    def excitation(self, u: float, tick: int) -> float:
        """clip(u (1 + cv z), 0, 1) [1]."""
        return min(max(u * (1.0 + self.cv * self.normal(tick)), 0.0), 1.0)
