"""Spindle Ia and II afferents as hybrid dynamical filters (Spirito 2025, §5.1, Tables 5–6).

Each spindle is a hybrid automaton in the HyEQ form (C, f, D, g):

* **flow** on C:  ẋ = p·(G·L − x),  ṗ = 0,  Ġ = 0, with G = K_L (Ia) or ξ·K_L^II (II);
* **jumps** on D = D1 ∪ D2 ∪ D3: the sign of L̇ selects a mode, and the parameters jump
  to the mode's values when they differ from them (x⁺ = x):

  ======  ==========  =================  =============
  set     condition   Ia: (K_L, p)⁺      II: (ξ, p)⁺
  ======  ==========  =================  =============
  D1      L̇ < 0       (0, p̄)             (0, p̄)
  D2      L̇ > 0       (K̄_L, p̄)           (1, p̄)
  D3      L̇ = 0       (0, p̲)             (0, p̲)
  ======  ==========  =================  =============

* **output** y = sat₀(x + K_γ γ + K_L̇ L̇ [+ (1 − ξ) K_L^II (L − L̄) for II]).

"L̇ = 0" is read with a dead-band: |L̇| ≤ ``deadband`` is D3 (hold). Inputs: L the
spindle stretch [mm] (so that L̄ = 2.5 mm is a length threshold and K_L a gain in
pps/mm), L̇ [mm/s], γ the γ_d drive [pps]; output firing rate [pps]; poles [1/s].

One discrete step (:meth:`HybridSpindle.step`) applies the jump map for the inputs at the
step's start, evaluates the output there, then flows for dt with the exact solution of
the linear filter for L(t) = L + L̇·t (exact for ramps and holds).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

SHORTENING, HOLD, LENGTHENING = -1, 0, 1


def mode_of(L_dot: float, deadband: float) -> int:
    """D1 (L̇ < 0), D3 (|L̇| ≤ dead-band) or D2 (L̇ > 0)."""
    if L_dot > deadband:
        return LENGTHENING
    if L_dot < -deadband:
        return SHORTENING
    return HOLD


class SpindleState(NamedTuple):
    """Hybrid state: filter state x [pps], switched gain (K_L or ξ), pole p [1/s]."""

    x: float
    gain: float
    pole: float


@dataclass(frozen=True)
class SpindleIaParams:
    """Table 5; ``deadband`` [mm/s] is ours (docs/model.md)."""

    pole_fast: float = 85.0          # p̄_Ia [1/s]
    pole_slow: float = 3.858         # p̲_Ia [1/s]
    length_gain: float = 7.15        # K̄_L^Ia [pps/mm]
    velocity_gain: float = 5.15      # K_L̇^Ia [pps/(mm/s)]
    gamma_gain: float = 0.3514       # K_γ^Ia [pps/pps]
    deadband: float = 0.05           # |L̇| ≤ deadband is "L̇ = 0" [mm/s]


@dataclass(frozen=True)
class SpindleIIParams:
    """Table 6; ``deadband`` [mm/s] is ours (docs/model.md)."""

    pole_fast: float = 85.0          # p̄_II [1/s]
    pole_slow: float = 2.858         # p̲_II [1/s]
    length_gain: float = 4.334       # K_L^II [pps/mm]
    velocity_gain: float = 0.9184    # K_L̇^II [pps/(mm/s)]
    gamma_gain: float = 0.343        # K_γ^II [pps/pps]
    threshold: float = 2.5           # L̄ [mm]
    deadband: float = 0.05           # [mm/s]


class HybridSpindle:
    """Shared hybrid machinery; subclasses give the jump table, flow gain and output."""

    def __init__(self, params):
        self.params = params
        self.jump_table = self._jump_table(params)

    def initial_state(self) -> SpindleState:
        """Unstretched filter at rest (x = 0) in the hold mode D3."""
        gain, pole = self.jump_table[HOLD]
        return SpindleState(0.0, gain, pole)

    def jump(self, state: SpindleState, L_dot: float) -> SpindleState:
        """g on D: parameters to the mode's values; identity on C (already there)."""
        gain, pole = self.jump_table[mode_of(L_dot, self.params.deadband)]
        if state.gain == gain and state.pole == pole:
            return state
        return SpindleState(state.x, gain, pole)

    def flow(self, state: SpindleState, L: float, L_dot: float, dt: float) -> SpindleState:
        """Exact solution of ẋ = p (G L(t) − x) over dt for L(t) = L + L̇ t."""
        G = self.flow_gain(state.gain)
        p = state.pole
        lag = G * L_dot / p
        start = G * L - lag
        end = G * (L + L_dot * dt) - lag
        x = end + (state.x - start) * math.exp(-p * dt)
        return SpindleState(x, state.gain, p)

    def step(self, state: SpindleState, L: float, L_dot: float, gamma: float, dt: float):
        """One discrete step: jump, output at the step start, exact flow → (state, y)."""
        state = self.jump(state, L_dot)
        y = self.output(state, L, L_dot, gamma)
        return self.flow(state, L, L_dot, dt), y

    def response(self, t, L, L_dot, gamma=0.0) -> np.ndarray:
        """Firing rate [pps] along a sampled trajectory (t [s], L [mm], L̇ [mm/s], γ [pps])."""
        t = np.asarray(t, dtype=float)
        L, L_dot, gamma = (np.broadcast_to(np.asarray(v, dtype=float), t.shape).tolist()
                           for v in (L, L_dot, gamma))
        dts = np.diff(t, append=t[-1]).tolist()
        state, rates = self.initial_state(), []
        for k, dt in enumerate(dts):
            state, y = self.step(state, L[k], L_dot[k], gamma[k], dt)
            rates.append(y)
        return np.array(rates)


class SpindleIa(HybridSpindle):
    """Primary (Ia) afferent, §5.1.1: velocity-sensitive, silent while shortening."""

    def __init__(self, params: SpindleIaParams = SpindleIaParams()):
        super().__init__(params)

    @staticmethod
    def _jump_table(p):
        return {SHORTENING: (0.0, p.pole_fast), LENGTHENING: (p.length_gain, p.pole_fast),
                HOLD: (0.0, p.pole_slow)}

    @staticmethod
    def flow_gain(gain: float) -> float:
        return gain                                     # G = K_L

    def output(self, state: SpindleState, L: float, L_dot: float, gamma: float) -> float:
        p = self.params
        y = state.x + p.gamma_gain * gamma + p.velocity_gain * L_dot
        return y if y > 0.0 else 0.0


class SpindleII(HybridSpindle):
    """Secondary (II) afferent, §5.1.2: mostly length-coding."""

    def __init__(self, params: SpindleIIParams = SpindleIIParams()):
        super().__init__(params)

    @staticmethod
    def _jump_table(p):
        return {SHORTENING: (0.0, p.pole_fast), LENGTHENING: (1.0, p.pole_fast),
                HOLD: (0.0, p.pole_slow)}

    def flow_gain(self, xi: float) -> float:
        return xi * self.params.length_gain             # G = ξ K_L

    def output(self, state: SpindleState, L: float, L_dot: float, gamma: float) -> float:
        p = self.params
        y = (state.x + p.gamma_gain * gamma + p.velocity_gain * L_dot
             + (1.0 - state.gain) * p.length_gain * (L - p.threshold))
        return y if y > 0.0 else 0.0
