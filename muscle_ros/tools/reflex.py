"""`muscle-ros reflex CONFIG [--overlay FILE]… --velocities 0.5,1,2,4 --out DIR`: the
stretch reflex of one muscle against stretch velocity, and its latency to a tendon tap.

Each run holds the joint in a servo (``stretch.enabled``: graph/experiment.py) and drives
every muscle with the constant descending command of ``cns.controller: tonic``
(``DRIVE_PPS``: a muscle at rest, its pool far from its ceiling, as in a clinical
stretch test), then
stretches ``--muscle`` (default: the first) by ``--amplitude`` L_o at each velocity. The
same stretch runs twice, segment on and off (``spinal.enabled``); the **reflex force** is
F_on − F_off of the stretched muscle [F_o; N in SI presets], so what the muscle does by
itself (its stiffness, its passive force) cancels. Measured per run:

* peak reflex force = max of the reflex force from stretch onset to the end of the hold;
* reflex latency = first tick after onset at which the reflex force exceeds
  ``ONSET_FRACTION`` of its peak, minus the onset [ms] (None without a reflex).

Writes DIR/reflex.json (the list ``{velocity_L0_per_s, peak_reflex_force,
reflex_latency_ms}``), DIR/tap.json (the same for one tap), DIR/reflex_velocity.png and
DIR/reflex_tap.png. ``--graph`` also runs every segment-on stretch as a stepped ROS graph
(recorded) and checks that the bag equals the offline run to the bit.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..graph.config import add_overlay_argument, resolve
from ..graph.schema import STRETCH, Config, ConfigError, validate
from ..graph.simulate import muscle_topics, run_config
from ..graph.topology import Topology
from . import command

ONSET_FRACTION = 0.05
HOLD_S = 0.3                 # after the ramp: the hold in which the reflex settles
TAP = {"amplitude": 0.01, "velocity": 2.0}     # a short pulse: 5 ms up, 5 ms down
DRIVE_PPS = 30.0             # the descending drive of a muscle at rest in the test


def stretch_config(config: Config, muscle: str, shape: str, amplitude: float,
                   velocity: float, spinal: bool, drive_pps: float = DRIVE_PPS) -> Config:
    """``config`` with the servo stretch of ``muscle``, the tonic drive of ``drive_pps``,
    the segment on or off, and a run that ends HOLD_S after the stretch."""
    data = config.as_dict()
    data["cns"]["co_contraction"] = drive_pps
    start = data["stretch"]["start_s"]
    data["stretch"].update(enabled=True, muscle=muscle, shape=shape, amplitude=amplitude,
                           velocity=velocity)
    data["cns"]["controller"] = "tonic"
    data["spinal"]["enabled"] = spinal
    rise = amplitude / velocity * (1 if shape == "ramp" else 2)
    data["run"]["duration_s"] = start + rise + HOLD_S
    return validate(data, f"{config.source} ({shape} {velocity:g} L_o/s, "
                          f"segment {'on' if spinal else 'off'})")


def measure(config: Config, on: dict, off: dict, muscle: str) -> dict:
    """Reflex force, its peak and latency (module doc) from the two traces."""
    state = muscle_topics(muscle)["state"]
    reflex = np.array([s.effort for s in on[state]]) - np.array([s.effort for s in off[state]])
    t = np.arange(len(reflex)) * config.dt
    onset = config.stretch["start_s"]
    after = t >= onset - 1e-12
    peak = float(reflex[after].max())
    latency = None
    if peak > 0.0:
        first = np.flatnonzero(after & (reflex > ONSET_FRACTION * peak))[0]
        latency = (t[first] - onset) * 1e3
    return {"velocity_L0_per_s": config.stretch["velocity"], "peak_reflex_force": peak,
            "reflex_latency_ms": latency, "t": t, "reflex": reflex}


def stretch_pair(config: Config, muscle: str, shape: str, amplitude: float,
                 velocity: float) -> tuple:
    """(segment-on config, measurement, on trace) of one stretch."""
    on_config = stretch_config(config, muscle, shape, amplitude, velocity, True)
    on = run_config(on_config)
    off = run_config(stretch_config(config, muscle, shape, amplitude, velocity, False))
    return on_config, measure(on_config, on, off, muscle), on


def public(m: dict) -> dict:
    return {k: m[k] for k in ("velocity_L0_per_s", "peak_reflex_force", "reflex_latency_ms")}


def graph_equals_offline(config: Config, trace: dict, bag_dir: Path) -> bool:
    """Run ``config`` as a stepped ROS graph, recorded in ``bag_dir``; True when every
    recorded muscle α and force equals the offline ``trace`` to the bit."""
    import yaml
    from ..bag import read_bag
    from ..bringup import up
    data = config.as_dict()
    data["run"]["mode"] = "stepped"
    path = bag_dir.with_suffix(".yaml")
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    if up(path, bag_dir, log=lambda line: None) != 0:
        raise RuntimeError(f"the graph run of {config.source} failed (bag: {bag_dir})")
    messages, topology = read_bag(bag_dir), Topology(config)
    for m in config.muscles:
        t = muscle_topics(m["name"])
        alpha = [msg.data for _, msg in messages[topology.topic(t["alpha"])]]
        force = [msg.effort[0] for _, msg in messages[topology.topic(t["state"])]]
        if (alpha != trace[t["alpha"]]
                or force != [s.effort for s in trace[t["state"]]]):
            return False
    return True


def plot_velocity(results: list, unit: str, muscle: str, out) -> Path:
    import matplotlib.pyplot as plt
    from .plot import save_figure
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for r in results:
        ax.plot(r["t"] * 1e3, r["reflex"], label=f"{r['velocity_L0_per_s']:g} L_o/s")
    ax.set(xlabel="time [ms]", ylabel=f"reflex force F_on − F_off [{unit}]",
           title=f"{muscle}: ramp stretches")
    ax.legend()
    v = [r["velocity_L0_per_s"] for r in results]
    bx.plot(v, [r["peak_reflex_force"] for r in results], "o-")
    bx.set(xlabel="stretch velocity [L_o/s]", ylabel=f"peak reflex force [{unit}]",
           title="velocity dependence (Lance 1980)")
    bx.grid(alpha=0.3)
    return save_figure(fig, out, 120)


def plot_tap(tap: dict, trace: dict, config: Config, muscle: str, unit: str, out) -> Path:
    import matplotlib.pyplot as plt
    from ..graph.experiment import stretch_profile
    from .plot import save_figure
    t = tap["t"]
    p = config.stretch
    s = [stretch_profile(x, p["shape"], p["start_s"], p["amplitude"], p["velocity"])[0]
         for x in t]
    topics = muscle_topics(muscle)
    ms = (t - p["start_s"]) * 1e3
    window = (ms >= -10) & (ms <= 60)
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    series = [(np.array(s), "stretch [L_o]"), (np.array(trace[topics["ia"]]), "Ia [pps]"),
              (np.array(trace[topics["alpha"]]), "α [pps]"),
              (tap["reflex"], f"reflex force [{unit}]")]
    for ax, (y, label) in zip(axes, series):
        ax.plot(ms[window], y[window])
        ax.set_ylabel(label)
        ax.axvline(0.0, color="0.6", lw=0.8)
        if tap["reflex_latency_ms"] is not None:
            ax.axvline(tap["reflex_latency_ms"], color="C3", lw=0.8, ls="--")
    latency = tap["reflex_latency_ms"]
    axes[0].set_title(f"{muscle}: tendon tap ({p['amplitude']:g} L_o at {p['velocity']:g} L_o/s)"
                      + (f", reflex latency {latency:.1f} ms" if latency is not None else ""))
    axes[-1].set_xlabel("time from tap onset [ms]")
    return save_figure(fig, out, 120)


def write_report(config: Config, velocities, out_dir, muscle=None, amplitude=STRETCH["amplitude"].default,
         graph=False) -> dict:
    """Run the ramps and the tap (module doc); → {"ramps": [...], "tap": {...}}."""
    if not config.spinal["enabled"]:
        raise ConfigError(f"{config.source}: spinal.enabled is false: the reflex command "
                          f"needs the segment (add --overlay config/overlays/spinal.yaml)")
    names = [m["name"] for m in config.muscles]
    muscle = muscle or names[0]
    if muscle not in names:
        raise ConfigError(f"--muscle {muscle!r}: not a muscle of {config.source} "
                          f"(have {', '.join(names)})")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    unit = "N" if any(m["max_force"] != 1.0 for m in config.muscles) else "F_o"
    ramps, runs = [], []
    for v in velocities:
        on_config, m, on = stretch_pair(config, muscle, "ramp", amplitude, v)
        ramps.append(m)
        runs.append((on_config, on))
    tap_config, tap, tap_trace = stretch_pair(config, muscle, "tap", TAP["amplitude"],
                                              TAP["velocity"])
    report = {"ramps": [public(r) for r in ramps], "tap": public(tap), "muscle": muscle,
              "amplitude_L0": amplitude, "force_unit": unit}
    if graph:
        report["graph_equals_offline"] = [
            graph_equals_offline(c, trace, out_dir / f"bag_{i}")
            for i, (c, trace) in enumerate(runs)]
    (out_dir / "reflex.json").write_text(json.dumps(report["ramps"], indent=1))
    (out_dir / "tap.json").write_text(json.dumps(report["tap"], indent=1))
    plot_velocity(ramps, unit, muscle, out_dir / "reflex_velocity.png")
    plot_tap(tap, tap_trace, tap_config, muscle, unit, out_dir / "reflex_tap.png")
    return report


def arguments(parser):
    parser.add_argument("config")
    add_overlay_argument(parser)
    parser.add_argument("--velocities", default="0.5,1,2,4", metavar="V,V,...",
                        help="ramp velocities [L_o/s]")
    parser.add_argument("--amplitude", type=float, default=STRETCH["amplitude"].default,
                        metavar="L_O", help="ramp stretch [L_o]")
    parser.add_argument("--muscle", help="the stretched muscle (default: the first)")
    parser.add_argument("--rate", type=float, metavar="HZ")
    parser.add_argument("--graph", action="store_true",
                        help="also run each ramp as a stepped ROS graph and compare to offline")
    parser.add_argument("--out", required=True, metavar="DIR")


def main(argv=None) -> int:
    """``muscle-ros reflex`` (module doc) → exit code: 0, 1 if a graph run differs from
    offline, 2 for bad input."""
    parser = command.parser("reflex", __doc__)
    arguments(parser)
    return command.run(_reflex, parser.parse_args(argv))


def _reflex(args) -> int:
    velocities = command.number_list(args.velocities, "--velocities",
                                     "positive L_o/s like 0.5,1,2,4", positive=True)
    config = resolve(args.config, args.overlays, rate=args.rate)
    report = write_report(config, velocities, args.out, args.muscle, args.amplitude,
                          args.graph)
    unit = report["force_unit"]
    for label, r in [*(("ramp", r) for r in report["ramps"]), ("tap ", report["tap"])]:
        latency = r["reflex_latency_ms"]
        print(f"{label} {r['velocity_L0_per_s']:6g} L_o/s  peak reflex force "
              f"{r['peak_reflex_force']:.4g} {unit}  latency "
              f"{'—' if latency is None else f'{latency:.1f} ms'}")
    if args.graph:
        print(f"graph run equals offline: {report['graph_equals_offline']}")
    print(f"wrote {args.out}/reflex.json, tap.json, reflex_velocity.png, reflex_tap.png")
    return 0 if all(report.get("graph_equals_offline", [True])) else 1


if __name__ == "__main__":
    raise SystemExit(main())
