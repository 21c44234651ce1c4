"""Evaluation model of isometric muscle force (Spirito 2025, §4.1, Eqs. 8–10, Tables 1–2).

Units: ``alpha`` α-motoneuron firing rate [pps]; ``L`` length [L/L_o]; forces [F/F_o].
The signs lost in the PDF text are reconstructed in docs/model.md (§ Evaluation model).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .domain import ALPHA_RANGE, check_policy, checked, relu


@dataclass(frozen=True)
class EvaluationParams:
    """Coefficients of Eq. 8 (Table 1) and Eq. 9 (Table 2), signs reconstructed."""

    c1: tuple = (1.134, 0.723, 0.0504, 11.3297, 643.259)   # A(α), rational
    c2: tuple = (0.574, -0.0211, 0.8477, 0.0008)           # μ(α), two exponentials
    c3: tuple = (0.4518, -0.01704, -0.1235, 0.04898)       # σ(α), harmonic
    f: tuple = (0.00381, 2.16582, 8.16634, 1.45388, -7.32, -7.4)  # F_p(L), Eq. 9


TABLES_1_2 = EvaluationParams()


class EvaluationModel:
    """F_ISO(α, L) = sat₀(F_L(α, L) + F_p(L)) (Eq. 10), with the Gaussian F_L of Eq. 8.

    ``policy`` handles α outside [0, 120] pps and L outside ``length_range``
    (see :mod:`muscle_ros.models.domain`).
    """

    length_range = (0.4, 1.5)

    def __init__(self, params: EvaluationParams = TABLES_1_2, policy: str = "clip"):
        self.params = params
        self.policy = check_policy(policy)

    def _inputs(self, alpha, L):
        return (checked(alpha, "alpha", *ALPHA_RANGE, self.policy),
                checked(L, "L", *self.length_range, self.policy))

    def amplitude(self, alpha):
        """A(α) = (c11 α² + c12 α + c13) / (α² + c14 α + c15), Eq. 8 [F/F_o]."""
        c11, c12, c13, c14, c15 = self.params.c1
        alpha = np.asarray(alpha, dtype=float)
        return (c11 * alpha**2 + c12 * alpha + c13) / (alpha**2 + c14 * alpha + c15)

    def optimal_length(self, alpha):
        """μ(α) = c21 exp(c22 α) + c23 exp(c24 α), Eq. 8 [L/L_o]."""
        c21, c22, c23, c24 = self.params.c2
        alpha = np.asarray(alpha, dtype=float)
        return c21 * np.exp(c22 * alpha) + c23 * np.exp(c24 * alpha)

    def width(self, alpha):
        """σ(α) = c31 + c32 cos(c34 α) + c33 sin(c34 α), Eq. 8 [L/L_o]."""
        c31, c32, c33, c34 = self.params.c3
        alpha = np.asarray(alpha, dtype=float)
        return c31 + c32 * np.cos(c34 * alpha) + c33 * np.sin(c34 * alpha)

    def active(self, alpha, L):
        """F_L(α, L) = A(α) exp(−((L − μ(α)) / σ(α))²), Eq. 8 [F/F_o]."""
        return self._active(*self._inputs(alpha, L))

    def _active(self, alpha, L):
        z = (L - self.optimal_length(alpha)) / self.width(alpha)
        return self.amplitude(alpha) * np.exp(-z * z)

    def passive(self, L):
        """F_p(L) = f1 + (f2 − f1) / (1 + 10^(f3 (f4 − L))) + f5 exp(f6 L), Eq. 9 [F/F_o].

        Negative below L ≈ 1 (Winters' compressive term), sigmoidal above.
        """
        return self._passive(checked(L, "L", *self.length_range, self.policy))

    def _passive(self, L):
        f1, f2, f3, f4, f5, f6 = self.params.f
        L = np.asarray(L, dtype=float)
        return f1 + (f2 - f1) / (1.0 + np.power(10.0, f3 * (f4 - L))) + f5 * np.exp(f6 * L)

    def net_force(self, alpha, L):
        """F_L + F_p before the saturation of Eq. 10 (negative below the rest length)."""
        alpha, L = self._inputs(alpha, L)
        return self._active(alpha, L) + self._passive(L)

    def force(self, alpha, L):
        """Isometric force F_ISO(α, L) ≥ 0, Eq. 10 [F/F_o]."""
        return relu(self.net_force(alpha, L))
