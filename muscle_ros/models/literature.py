"""Literature models of §3, with the same API as the paper's models, for comparison.

* :class:`BrownModel` — Brown et al. (Eqs. 2–3): F = A_f(α, L)·F_L(L)·F_V(L, L̇) + F_p(L).
* :class:`WintersModel` — Winters (Eqs. 4–6): F_ISO = F_L(α, L) + F_p(L), Gaussian with an
  activation-dependent mean and a passive term that is negative below L_m0.

Both take ``alpha`` in pps (0–120) like the rest of the package: Winters' activation is
α/120; Brown's frequency is in units of f₀.₅ (the rate of half-maximal force), so
α/``half_force_rate``. Reconstructed signs: docs/model.md (§ Literature models).
"""
from __future__ import annotations

import numpy as np

from .domain import ALPHA_RANGE, check_policy, checked, relu

E3, E6 = np.expm1(3.0), np.expm1(6.0)


class BrownModel:
    """Brown et al. simplified model (R = 1), Eq. 3; lengths in L/L_o, L̇ in L_o/s."""

    length_range = (0.4, 1.5)

    def __init__(self, half_force_rate: float = 29.3, policy: str = "clip"):
        #: f₀.₅ [pps]; default: least-squares match of A_f·F_L to the evaluation model's
        #: active force on α ∈ [0, 120], L ∈ [0.4, 1.5] (docs/model.md).
        self.half_force_rate = half_force_rate
        self.policy = check_policy(policy)

    def activation(self, alpha, L):
        """A_f = 1 − exp(−(f / (0.56 N_f))^N_f), N_f = 2.11 + 4.16 (1/L − 1)."""
        f = checked(alpha, "alpha", *ALPHA_RANGE, self.policy) / self.half_force_rate
        n_f = 2.11 + 4.16 * (1.0 / np.asarray(L, dtype=float) - 1.0)
        return -np.expm1(-((f / (0.56 * n_f)) ** n_f))

    def force_length(self, L):
        """F_L = exp(−|(L^1.93 − 1) / 1.03|^1.87)."""
        L = np.asarray(checked(L, "L", *self.length_range, self.policy), dtype=float)
        return np.exp(-np.abs((L**1.93 - 1.0) / 1.03) ** 1.87)

    def force_velocity(self, L, L_dot):
        """F_V: (−5.72 − L̇)/(−5.72 + (1.38 + 2.09 L) L̇) if L̇ ≤ 0, else
        (0.62 − (−2.5 + 4.21 L − 2.67 L²) L̇)/(0.62 + L̇)."""
        L = np.asarray(L, dtype=float)
        v = np.asarray(checked(L_dot, "L_dot", -np.inf, np.inf, self.policy), dtype=float)
        shortening = (-5.72 - v) / (-5.72 + (1.38 + 2.09 * L) * v)
        # |L̇| only guards the branch that np.where discards against 0/0 at L̇ = −0.62
        lengthening = (0.62 - (-2.5 + 4.21 * L - 2.67 * L**2) * v) / (0.62 + np.abs(v))
        return np.where(v <= 0.0, shortening, lengthening)

    def passive(self, L):
        """F_p = −0.02 exp(13.8 − 18.7 L): thick-filament compression at short lengths."""
        L = np.asarray(checked(L, "L", *self.length_range, self.policy), dtype=float)
        return -0.02 * np.exp(13.8 - 18.7 * L)

    def active(self, alpha, L, L_dot=0.0):
        L = checked(L, "L", *self.length_range, self.policy)
        return self.activation(alpha, L) * self.force_length(L) * self.force_velocity(L, L_dot)

    def net_force(self, alpha, L, L_dot=0.0):
        return self.active(alpha, L, L_dot) + self.passive(L)

    def force(self, alpha, L, L_dot=0.0):
        """Total force, saturated at zero like Eq. 10 [F/F_o]."""
        return relu(self.net_force(alpha, L, L_dot))


class WintersModel:
    """Winters' isometric model, Eqs. 4–6, with L_CE/L_m0 = L (lengths in L/L_o)."""

    length_range = (0.4, 1.5)

    def __init__(self, policy: str = "clip"):
        self.policy = check_policy(policy)

    def active(self, alpha, L):
        """F_L = a·exp(−((L − 1.05 − 0.2 (1 − a)) / 0.4)²), a = α/120 (Eq. 5)."""
        a = checked(alpha, "alpha", *ALPHA_RANGE, self.policy) / ALPHA_RANGE[1]
        L = np.asarray(checked(L, "L", *self.length_range, self.policy), dtype=float)
        return a * np.exp(-(((L - 1.05 - 0.2 * (1.0 - a)) / 0.4) ** 2))

    def passive(self, L):
        """F_p = (e^{5(L−1)} − 1)/(e³ − 1) for L ≥ 1, −(e^{(60/7)(1−L)} − 1)/(e⁶ − 1) below (Eq. 6)."""
        L = np.asarray(checked(L, "L", *self.length_range, self.policy), dtype=float)
        return np.where(L >= 1.0, np.expm1(3.0 / 0.6 * (L - 1.0)) / E3,
                        -np.expm1(6.0 / 0.7 * (1.0 - L)) / E6)

    def net_force(self, alpha, L):
        return self.active(alpha, L) + self.passive(L)

    def force(self, alpha, L):
        """F_ISO = sat₀(F_L + F_p) [F/F_o]."""
        return relu(self.net_force(alpha, L))
