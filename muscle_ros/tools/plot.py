"""`muscle-ros plot BAG_OR_CSV --out PNG`: the saccade run at a glance.

Reads a rosbag2 directory recorded by the bring-up (via :func:`muscle_ros.bag.read_bag`)
or a CSV written by ``muscle-ros simulate`` and draws θ and θ*, the α commands, the
muscle forces and the spindle rates against time.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..graph.blocks import TARGET_TOPIC, eye_topic


def save_figure(fig, out, dpi: int) -> Path:
    """Lay ``fig`` out, write it to ``out`` (directories created), close it; → the path."""
    import matplotlib.pyplot as plt
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _series_from_csv(path: Path) -> dict:
    """CSV columns → {key: (t, values)}, every series on the CSV's t ({} without t, θ)."""
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows or not {"t", "theta"} <= set(rows[0]):
        return {}
    columns = {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}
    return {key: (columns["t"], v) for key, v in columns.items() if key != "t"}


SIM_STAMPS_S = 1e6
"""A first eye stamp below this [s] is sim time (stepped: tick 0 at 0 s), not wall time."""


def _series_from_bag(path: Path) -> dict:
    """The bag's series {key: (t [s], values)} in the CSV's column names. Times start at
    the eye's first stamp. Stepped bags (sim-time stamps, one message per topic and tick):
    the n-th message of every topic is tick n (of a topic the bag's ``muscle_ros.tick_ratio``
    gives a ratio m, tick n·m: docs/running.md § Multi-rate). Realtime bags (each node on its own timer,
    counts differ): a Float64 is placed at its receive time, moved onto the stamps'
    clock by the eye's first receive − stamp offset."""
    from ..bag import custom_data, read_bag
    messages = read_bag(path)
    every = json.loads(custom_data(path).get("muscle_ros.tick_ratio", "{}"))
    eye_at = next((t for t in messages if t.endswith("/" + eye_topic())), None)  # any namespace
    if eye_at is None or not messages[eye_at]:
        return {}
    namespace = eye_at[:-len(eye_topic())]
    eye = messages[eye_at]
    stamp_ns = lambda msg: msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec  # noqa: E731
    t0_ns = stamp_ns(eye[0][1])                         # integers: epoch stamps in float lose µs
    sim_time = t0_ns < SIM_STAMPS_S * 1e9
    offset_ns = eye[0][0] - t0_ns                       # receive − stamp, realtime

    def stamps(msgs):
        return np.array([stamp_ns(m) - t0_ns for _, m in msgs]) * 1e-9

    t_eye = stamps(eye)

    def times(msgs, topic):
        if sim_time:
            return t_eye[::every.get(topic, 1)][:len(msgs)]
        return np.array([t_ns - offset_ns - t0_ns for t_ns, _ in msgs]) * 1e-9

    series = {"theta": (t_eye, np.array([m.position[0] for _, m in eye]))}
    targets = messages.get(namespace + TARGET_TOPIC, [])
    series["target"] = (times(targets, namespace + TARGET_TOPIC), np.array([m.data for _, m in targets]))
    for topic, msgs in messages.items():
        if not topic.startswith(namespace):
            continue
        parts = topic[len(namespace):].split("/")
        if len(parts) != 2 or parts[0] in ("eye", "cns"):
            continue
        name, leaf = parts
        if leaf == "state":
            series[f"{name}_F"] = (stamps(msgs), np.array([m.effort[0] for _, m in msgs]))
        elif leaf in ("alpha", "spindle_ia", "spindle_ii"):
            key = {"alpha": "alpha", "spindle_ia": "ia", "spindle_ii": "ii"}[leaf]
            series[f"{name}_{key}"] = (times(msgs, topic), np.array([m.data for _, m in msgs]))
    return series


class PlotError(ValueError):
    """The input is not a run this plot can draw; the message names it."""


def load_series(path) -> dict:
    """{key: (t [s], values)} of a bag directory or a ``muscle-ros simulate`` CSV;
    PlotError for a missing path, a CSV without the simulate columns or a bag without
    eye samples."""
    path = Path(path)
    if not path.exists():
        raise PlotError(f"{path}: no such bag directory or CSV")
    series = _series_from_bag(path) if path.is_dir() else _series_from_csv(path)
    if not len(series.get("theta", ((), ()))[1]):
        raise PlotError(f"{path}: no eye samples (θ) to plot: a bag with "
                        f"{eye_topic()} or a `muscle-ros simulate` CSV")
    return series


def plot(path, out) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = load_series(path)
    muscles = sorted({k.rsplit("_", 1)[0] for k in s if k.endswith("_alpha")})
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(*s["theta"], label="θ (eye)")
    if len(s["target"][1]):
        axes[0].step(*s["target"], where="post", ls="--", label="θ* (target)")
    axes[0].set_ylabel("angle [rad]")
    for i, m in enumerate(muscles):
        colour = f"C{i + 2}"
        axes[1].plot(*s[f"{m}_alpha"], color=colour, label=m)
        axes[2].plot(*s[f"{m}_F"], color=colour, label=m)
        axes[3].plot(*s[f"{m}_ia"], color=colour, label=f"{m} Ia")
        axes[3].plot(*s[f"{m}_ii"], color=colour, ls="--", label=f"{m} II")
    axes[1].set_ylabel("α [pps]")
    axes[2].set_ylabel("F [F/F_o; N in\nan SI preset]")
    axes[3].set_ylabel("spindle [pps]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"muscle_ros saccades: {Path(path).name}")
    return save_figure(fig, out, dpi=90)
