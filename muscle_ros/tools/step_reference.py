"""The step-rate reference of the human preset (issue 17, docs/numerics.md): saccades of the
same config at a fine rate, every node at that rate, against which a coarse run is judged.

    python -m muscle_ros.tools.step_reference --rate 40000 \\
        --amplitudes 2,5,10,20,30,40 --out test/data/human_step_reference.json

runs ``config/oculomotor_human.yaml`` (or ``--config``) offline with ``run.rate_hz`` set to
``--rate`` and writes, per amplitude A [°], the peak velocity [°/s], the final position
θ(onset + 150 ms) [°] and the duration [ms] of the saccade 0 → A of ``muscle-ros
saccades`` (:mod:`.saccades`). At 40 kHz this takes minutes; ``make test`` compares the
committed file with a 1 kHz run instead (``test/test_saccades.py``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ..graph.schema import load, validate
from .saccades import SETTLE_S, STEP_TIME_S, VELOCITY_THRESHOLD_DEG_S, simulate_saccade

REPO = Path(__file__).resolve().parents[2]
HUMAN = REPO / "config" / "oculomotor_human.yaml"
PEAK_TOLERANCE = 0.03          # issue 17: peak velocity within 3 % of the reference
FINAL_TOLERANCE_DEG = 0.1      # and the final position within 0.1°


def at_rate(config, rate_hz: float):
    """``config`` with every node at ``rate_hz``."""
    data = config.as_dict()
    data["run"]["rate_hz"] = rate_hz
    return validate(data, f"{config.source} (run.rate_hz {rate_hz:g})")


def saccade_metrics(config, amplitude_deg: float) -> dict:
    """Peak velocity [°/s], θ at onset + SETTLE_S [°] and duration [ms] of the saccade
    0 → ``amplitude_deg`` (onset/end at VELOCITY_THRESHOLD_DEG_S, as ``muscle-ros saccades``)."""
    s = simulate_saccade(config, amplitude_deg)
    t, theta, omega = s["t"], s["theta"], s["omega"]
    fast = np.flatnonzero((t >= STEP_TIME_S) & (np.abs(omega) > VELOCITY_THRESHOLD_DEG_S))
    if len(fast) == 0:
        raise ValueError(f"no saccade at {amplitude_deg:g}°")
    onset = int(fast[0])
    peak = onset + int(np.argmax(np.abs(omega[onset:])))
    slow = np.flatnonzero(np.abs(omega[peak:]) < VELOCITY_THRESHOLD_DEG_S)
    end = peak + int(slow[0]) if len(slow) else len(t) - 1
    settle = min(onset + int(round(SETTLE_S / config.dt)), len(t) - 1)
    return {"peak_velocity_deg_s": float(np.abs(omega[peak])),
            "final_position_deg": float(theta[settle]),
            "duration_ms": float((t[end] - t[onset]) * 1e3)}


def reference(config, amplitudes) -> dict:
    """{amplitude as text: metrics} of ``config`` as given (its own rate)."""
    return {f"{A:g}": saccade_metrics(config, A) for A in amplitudes}


def deviations(run: dict, ref: dict) -> dict:
    """Per amplitude: (peak velocity deviation as a fraction, final position deviation [°])
    of ``run`` from ``ref`` (both :func:`reference` results)."""
    return {A: ((r["peak_velocity_deg_s"] - ref[A]["peak_velocity_deg_s"])
                / ref[A]["peak_velocity_deg_s"],
                r["final_position_deg"] - ref[A]["final_position_deg"])
            for A, r in run.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m muscle_ros.tools.step_reference",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--config", default=str(HUMAN))
    p.add_argument("--rate", type=float, default=40000.0, help="run.rate_hz of every node")
    p.add_argument("--amplitudes", default="2,5,10,20,30,40", help="degrees, comma-separated")
    p.add_argument("--out", required=True, help="JSON to write")
    args = p.parse_args(argv)
    config = at_rate(load(args.config), args.rate)
    amplitudes = [float(a) for a in args.amplitudes.split(",")]
    result = {"command": "python -m muscle_ros.tools.step_reference " + " ".join(
                  argv if argv is not None else sys.argv[1:]),
              "config": Path(args.config).name, "rate_hz": args.rate,
              "coupling": config.eye["coupling"],
              "metrics": "peak |ω| [°/s]; θ at onset + 150 ms [°]; duration [ms] (onset/end "
                         f"at |ω| = {VELOCITY_THRESHOLD_DEG_S:g} °/s); saccade 0 → A at "
                         f"{STEP_TIME_S:g} s",
              "saccades": {}}
    for A in amplitudes:
        result["saccades"][f"{A:g}"] = saccade_metrics(config, A)
        print(f"{A:g}° {json.dumps(result['saccades'][f'{A:g}'])}", flush=True)
    Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
