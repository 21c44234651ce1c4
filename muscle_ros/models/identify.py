"""Re-identification of the control model from the evaluation model (paper §4.2 method).

1. Rest lengths: for each α on a grid, L0(α) is the root of F_L + F_p in L (the
   length where the evaluation model's unsaturated force changes sign), and Table 3's
   quadratic in α is fitted to them by least squares with L0(0) pinned to the passive
   rest length (Table 3 pins it too: ℓ3 = 1; pinned, the fit lands within 4 % of
   Table 3's ℓ1, ℓ2 and lowers the maximal force residual from 0.136 to 0.105).
2. Equivalent stiffness: K(α, L) = (F_L + F_p)(α, L) / (L − L0(α)); Table 4's form
   (cubic in α, sextic in L) is fitted by least squares weighted by (L − L0)², i.e. the
   residual minimized is the force residual K·(L − L0) − (F_L + F_p), which stays well
   posed at L = L0 where the quotient is 0/0.

Scaled variables a = α/120, ℓ = (L − 0.95)/0.55 ∈ [−1, 1] keep the normal equations
well conditioned. ``muscle-ros identify`` runs :func:`identify` and writes the JSON the
package ships.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from .control import ALPHA_SCALE, IDENTIFIED_FILE, ControlCoefficients, ControlModel
from .evaluation import EvaluationModel

LENGTH_RANGE = (0.4, 1.5)
ALPHA_GRID = np.linspace(0.0, 120.0, 121)          # pps, 1 pps step
LENGTH_GRID = np.linspace(0.4, 1.5, 221)           # L/L_o, 0.005 step
CENTER = 0.5 * (LENGTH_RANGE[0] + LENGTH_RANGE[1])
SCALE = 0.5 * (LENGTH_RANGE[1] - LENGTH_RANGE[0])


def evaluation_rest_lengths(model: EvaluationModel, alphas=ALPHA_GRID) -> np.ndarray:
    """Root of the unsaturated evaluation force in L ∈ [0.3, 1.3] for each α [L/L_o]."""
    roots = []
    for alpha in alphas:
        f = lambda L: float(model.net_force(float(alpha), L))  # noqa: E731
        grid = np.linspace(0.3, 1.3, 201)
        with np.errstate(all="ignore"):
            values = np.array([f(L) for L in grid])
        i = int(np.flatnonzero((values[:-1] < 0) & (values[1:] >= 0))[0])
        roots.append(brentq(f, grid[i], grid[i + 1], xtol=1e-14))
    return np.array(roots)


@dataclass
class Residuals:
    """Force residual of a control model against the evaluation model on a grid."""

    max_abs: float
    rms: float
    norm2: float
    points: int

    def as_dict(self) -> dict:
        return {"max_abs": self.max_abs, "rms": self.rms, "norm2": self.norm2,
                "points": self.points}


def residuals(control: ControlModel, evaluation: EvaluationModel,
              alphas=ALPHA_GRID, lengths=LENGTH_GRID) -> Residuals:
    """Residuals of the saturated forces, control − evaluation, on α × L."""
    a, L = np.meshgrid(alphas, lengths, indexing="ij")
    r = control.force(a, L) - evaluation.force(a, L)
    return Residuals(float(np.abs(r).max()), float(np.sqrt(np.mean(r**2))),
                     float(np.linalg.norm(r)), int(r.size))


def identify(evaluation: EvaluationModel | None = None) -> tuple[ControlCoefficients, dict]:
    """Fit L0(α) and K(α, L) to the evaluation model; return coefficients and a report."""
    evaluation = evaluation or EvaluationModel(policy="extrapolate")
    rest = evaluation_rest_lengths(evaluation)
    a = ALPHA_GRID / ALPHA_SCALE
    slope_curvature = np.linalg.lstsq(np.stack([a, a * a], 1), rest - rest[0], rcond=None)[0]
    rest_coeffs = np.array([rest[0], *slope_curvature])

    aa, LL = np.meshgrid(a, LENGTH_GRID, indexing="ij")
    stretch = LL - np.polynomial.polynomial.polyval(aa, rest_coeffs)
    ell = (LL - CENTER) / SCALE
    design = np.stack([(aa**i * ell**j * stretch).ravel() for i in range(4) for j in range(7)], 1)
    target = evaluation.net_force(aa * ALPHA_SCALE, LL).ravel()
    k, *_ = np.linalg.lstsq(design, target, rcond=None)

    coeffs = ControlCoefficients("identified", tuple(float(c) for c in rest_coeffs),
                                 tuple(tuple(float(c) for c in k[7 * i:7 * i + 7]) for i in range(4)),
                                 CENTER, SCALE)
    model = ControlModel(coeffs, policy="extrapolate")
    report = {
        "rest_length_fit_max_abs": float(np.abs(model.rest_length(ALPHA_GRID) - rest).max()),
        "design_condition_number": float(np.linalg.cond(design)),
        "residuals_vs_evaluation": residuals(model, evaluation).as_dict(),
        "grid": {"alpha_pps": [0.0, 120.0, len(ALPHA_GRID)],
                 "length": [*LENGTH_RANGE, len(LENGTH_GRID)]},
    }
    return coeffs, report


def default_output() -> Path:
    return Path(__file__).with_name("data") / IDENTIFIED_FILE


def write_identified(path: Path | None = None) -> dict:
    """Run :func:`identify` and write the shipped JSON; return the report."""
    coeffs, report = identify()
    coeffs.to_json(path or default_output(), report=report)
    return report
