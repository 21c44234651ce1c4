"""The neuromuscular models of Spirito (2025), ROS-free: equations as vectorized functions
and small step objects. Units: α [pps], L [L/L_o], F [F/F_o], θ [rad], t [s], spindle
stretch [mm]."""
from .control import ControlCoefficients, ControlModel
from .domain import DomainWarning
from .evaluation import EvaluationModel, EvaluationParams
from .eye import TABLE_7, TABLE_7_ALPHA, EyeParams, EyePlant, EyeState
from .literature import BrownModel, WintersModel
from .spindle import SpindleIa, SpindleIaParams, SpindleII, SpindleIIParams, SpindleState

__all__ = [
    "BrownModel", "ControlCoefficients", "ControlModel", "DomainWarning", "EvaluationModel",
    "EvaluationParams", "EyeParams", "EyePlant", "EyeState", "SpindleIa", "SpindleIaParams",
    "SpindleII", "SpindleIIParams", "SpindleState", "TABLE_7", "TABLE_7_ALPHA", "WintersModel",
]
