"""Issue 9: the inverse-model saccade generator (test/data/human_inverse_generator.yaml, the
human preset before issue 18), its main sequence and bad input; issue 17: the preset's
1 kHz against 40 kHz (config/oculomotor_human.yaml)."""
import copy
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest


from muscle_ros.graph import build
from muscle_ros.graph.cns import SpindleDecoder
from muscle_ros.graph.saccade import SaccadeGeneratorBlock
from muscle_ros.graph.schema import ConfigError, load, validate
from muscle_ros.graph.simulate import run, run_config
from muscle_ros.graph.topology import Topology
from muscle_ros.models import main_sequence
from muscle_ros.tools.saccades import MAX_FINAL_ERROR_DEG, MAX_OVERSHOOT, run_saccades
from muscle_ros.tools.step_reference import (FINAL_TOLERANCE_DEG, PEAK_TOLERANCE, at_rate,
                                             deviations, reference)

REPO = Path(__file__).resolve().parents[1]
HUMAN = REPO / "test/data/human_inverse_generator.yaml"
PRESET = REPO / "config/oculomotor_human.yaml"
CLI = [sys.executable, "-m", "muscle_ros.cli"]


@pytest.fixture(scope="module")
def human():
    return load(HUMAN)


@pytest.fixture(scope="module")
def main_seq(human):
    # issue 9's targets at 10 kHz: a duration resolves to a tick, and the 2° one is 0.5 ms
    # above its band's floor (the preset's 1 kHz is checked against 40 kHz below)
    results, _ = run_saccades(at_rate(human, 10000.0), [2, 5, 10, 15, 20, 30])
    return {r["amplitude_target_deg"]: r for r in results}


def test_norm_module():
    # the measured norms come back as they are; Carpenter: 2.2·10 + 21 = 43 ms
    assert main_sequence.peak_velocity_norm(15.0) == (352.0, 50.0, True)
    assert main_sequence.duration_norm(10.0) == pytest.approx((43.0, 34.4, 51.6))
    a, b = main_sequence.power_law()
    mean, sd, measured = main_sequence.peak_velocity_norm(10.0)
    assert not measured and mean == pytest.approx(a * 10.0**b) and sd == pytest.approx(39.5)


@pytest.mark.parametrize("amplitude", [2, 5, 10, 15, 20, 30])
def test_main_sequence_targets(main_seq, amplitude):
    r = main_seq[amplitude]
    v_mean, v_sd, _ = main_sequence.peak_velocity_norm(amplitude)
    d_mean, d_lo, d_hi = main_sequence.duration_norm(amplitude)
    assert abs(r["peak_velocity_deg_s"] - v_mean) <= v_sd, r
    assert d_lo <= r["duration_ms"] <= d_hi, r
    assert r["final_error_deg"] <= MAX_FINAL_ERROR_DEG, r
    assert r["overshoot_percent"] <= 100 * MAX_OVERSHOOT, r
    assert abs(r["amplitude_deg"] - amplitude) <= MAX_FINAL_ERROR_DEG, r
    assert r["latency_ms"] == pytest.approx(200.0, abs=2.0)
    assert r["pass"]


def test_main_sequence_is_a_sequence(main_seq):
    v = [main_seq[a]["peak_velocity_deg_s"] for a in sorted(main_seq)]
    d = [main_seq[a]["duration_ms"] for a in sorted(main_seq)]
    assert v == sorted(v) and d == sorted(d)                  # both grow with amplitude


def test_one_kilohertz_is_within_tolerance_of_40_kilohertz():
    """Issue 17: the preset at its 1 kHz (eye.coupling impedance): saccades of 5–40° within
    3 % of peak velocity and 0.1° of final position (θ at onset + 150 ms) of the same config
    with every node at 40 kHz, test/data/human_step_reference.json (its "command" remakes
    it; minutes of CPU, so not here). Measured: docs/numerics.md § Measured."""
    human = load(PRESET)
    ref = json.loads((REPO / "test/data/human_step_reference.json").read_text())
    assert human.run["rate_hz"] == 1000.0 and human.eye["coupling"] == "impedance"
    assert ref["rate_hz"] == 40000.0 and ref["coupling"] == "impedance"
    for A, (peak, final) in deviations(reference(human, [5, 10, 20, 30, 40]),
                                       ref["saccades"]).items():
        assert abs(peak) <= PEAK_TOLERANCE and abs(final) <= FINAL_TOLERANCE_DEG, (A, peak, final)


def test_generator_steps_are_exact():
    """The burst's travel and the activation drive over one 1 ms tick equal 1000 ticks of
    1 µs (the continuous laws), whatever the tick: peak phase, knee, decay; pulse, pause."""
    human = load(HUMAN)
    gen = build.cns_block(human)
    peak = 5.0
    for error in (0.2, 0.0505, 0.03):                 # at the peak, across the knee, decaying
        fine, e = 0.0, error
        for _ in range(1000):
            step = gen.burst_travel(e, peak, 1e-6)
            fine, e = fine + step, e - step
        assert gen.burst_travel(error, peak, 1e-3) == pytest.approx(fine, rel=1e-9)
    for a, rate in ((0.08, 120.0), (0.08, 40.0), (0.5, 0.0), (0.3, 20.0)):
        fine = a
        for _ in range(1000):
            _, fine = gen.drive(0, fine, rate, 1e-6)
        alpha, coarse = gen.drive(0, a, rate, 1e-3)
        assert coarse == pytest.approx(fine, rel=1e-3, abs=1e-6), (a, rate)
        assert 0.0 <= alpha <= human.cns["burst_rate_max"]


def test_generator_has_the_cns_ports(human):
    gen, pi = build.cns_block(human), SpindleDecoder(human.muscles, 1.0, 40.0, 0.3, 0.0)
    assert isinstance(gen, SaccadeGeneratorBlock)
    assert gen.inputs == pi.inputs and gen.outputs == pi.outputs
    assert gen.name == "cns"


def test_pulse_exceeds_120_pps_and_antagonist_pauses(human):
    # above 120 pps while the drive stays at the excitation's bound for a whole tick: at
    # 1 kHz from 30° on (20°: 114 pps, the bound is left within the first tick), 20° at 5 kHz
    _, fine = run_saccades(at_rate(human, 5000.0), [20])
    assert max(fine[20]["medial_rectus_alpha"]) > 120.0       # the pulse onset (183 pps)
    _, series = run_saccades(human, [20, 30])
    assert max(series[30]["medial_rectus_alpha"]) > 120.0     # 271 pps
    s = series[20]
    t = s["t"]
    during = [a for tt, a, w in zip(t, s["lateral_rectus_alpha"], s["omega"]) if w > 100.0]
    assert during and max(during) == 0.0                     # antagonist silent


def test_spindle_calibration_corrects_a_model_mismatch(human):
    """The real muscles 15 % stronger than the CNS's internal model: the step alone leaves
    a fixation error; the spindle calibration removes it within seconds. Without it the
    error is constant from 2 s on (0.306° at 2, 3 … 8 s): 3 s of that run suffice."""
    data = human.as_dict()
    data["cns"]["targets"] = [[0.0, 0.0], [0.05, math.radians(10.0)]]
    data["run"]["rate_hz"] = 5000.0
    errors = {}
    for gain, duration in ((0.0, 3.0), (0.5, 8.0)):
        data["cns"]["calibration_gain"] = gain
        data["run"]["duration_s"] = duration
        model = validate(copy.deepcopy(data))
        plant = copy.deepcopy(data)
        for m in plant["muscles"]:
            m["max_force"] = 2.3
        plant["run"]["controller"] = "none"                 # the plant without its CNS
        blocks = [build.cns_block(model)] + [n.block for n in Topology(validate(plant)).nodes]
        eye = run(blocks, model.steps, model.dt)["eye/joint_states"]
        errors[gain] = math.degrees(eye[-1].position) - 10.0
    assert errors[0.0] > 0.25                                 # measured 0.306°
    assert abs(errors[0.5]) < 0.1                             # measured −0.028°


def test_non_finite_target_is_counted_not_propagated(human):
    gen = build.cns_block(human)
    state = gen.initial_state()
    inputs = {key: 0.0 for key in gen.inputs}
    for key in inputs:
        if key.endswith(".ii"):
            inputs[key] = state.held[list(gen.inputs).index(key)]
    inputs["target"] = float("nan")
    state, out = gen.step(state, inputs, human.dt)
    assert state.counters.rejected == 1
    assert all(math.isfinite(v) for v in out.values())


@pytest.mark.parametrize("patch, message", [
    ({"cns": {"targets": [[0.0, 0.0], [0.1, 0.9]]}}, "cns.targets[1]: 0.9 rad is beyond"),
    ({"cns": {"angle_limit_rad": 1.0}}, "cns.angle_limit_rad: 1.0 is not in (0, 0.7854]"),
    ({"muscles": {"activation_time_constant_s": 0.0}},
     "activation_time_constant_s: 0.0 is not in [0.0005, 0.2] s"),
    ({"muscles": {"deactivation_time_constant_s": 0.5}},
     "deactivation_time_constant_s: 0.5 is not in [0.0005, 0.2] s"),
    ({"eye": {"inertia": -4.3e-7}}, "eye.inertia: -4.3e-07 is not > 0"),
    ({"eye": {"damping": -1e-4}}, "eye.damping: -0.0001 is not >= 0"),
    ({"eye": {"stiffness": -1e-3}}, "eye.stiffness: -0.001 is not >= 0"),
    ({"muscles": {"max_force": 0.0}}, "max_force: 0.0 is not > 0"),
    ({"cns": {"controller": "pid"}}, "cns.controller: 'pid' is not pi_spindle|saccade_generator"),
])
def test_bad_values_are_config_errors(human, patch, message):
    data = human.as_dict()
    for section, values in patch.items():
        if section == "muscles":
            for m in data["muscles"]:
                m.update(values)
        else:
            data[section].update(values)
    with pytest.raises(ConfigError) as info:
        validate(data, "h.yaml")
    assert message in str(info.value)


def test_unreachable_angles_are_a_config_error(human):
    """Muscles too weak for the orbital elasticity at 45°: the static inverse has no rates."""
    data = human.as_dict()
    for m in data["muscles"]:
        m["max_force"] = 0.05
    with pytest.raises(ConfigError, match="not reachable: no static rates hold the eye"):
        build.cns_block(validate(data))


def test_cli_saccades_and_simulate(tmp_path, capsys):
    out = tmp_path / "sac"
    done = subprocess.run(CLI + ["saccades", str(HUMAN), "--amplitudes", "5", "--out", str(out),
                                 "--rate", "5000"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = json.loads((out / "saccades.json").read_text())
    assert report["saccades"][0]["amplitude_target_deg"] == 5.0 and report["all_pass"]
    assert (out / "main_sequence.png").stat().st_size > 0
    assert (out / "saccade_traces.png").stat().st_size > 0
    from muscle_ros.cli import main                          # the refusals in process
    for argv, says in ((["saccades", str(HUMAN), "--amplitudes", "50", "--out",
                         str(tmp_path / "x")], "50° is outside"),
                       (["saccades", str(REPO / "config/oculomotor.yaml"), "--out",
                         str(tmp_path / "y")], "needs saccade_generator")):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2 and says in capsys.readouterr().err
    csv_path = tmp_path / "h.csv"
    sim = subprocess.run(CLI + ["simulate", str(HUMAN), "--duration", "0.4", "--out",
                                str(csv_path)], capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    with open(csv_path) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == round(0.4 * load(HUMAN).run["rate_hz"]) + 1     # 401 at 1 kHz
    assert {"t", "theta", "omega"} <= set(rows[0])
    assert all(math.isfinite(float(r[c])) for r in rows for c in ("theta", "omega"))
    assert float(rows[-1]["theta"]) == pytest.approx(0.1745, abs=math.radians(0.5))


@pytest.mark.parametrize("start, end", [(10.0, -10.0), (-10.0, 0.0), (-20.0, 5.0), (15.0, 30.0)])
def test_saccades_across_the_midline_and_centripetal(human, start, end):
    """Not only from the primary position: the elasticity helps on the near side of the
    centre and loads on the far side (a sign error here once doubled the error)."""
    gen = build.cns_block(human)
    data = human.as_dict()
    data["eye"]["initial_angle"] = math.radians(start)
    for m, alpha in zip(sorted(data["muscles"], key=lambda m: -m["direction"]),
                        gen.hold_rates(math.radians(start))):
        m["initial_alpha"] = alpha                        # at rest at the start angle
    data["cns"]["targets"] = [[0.0, math.radians(start)], [0.05, math.radians(end)]]
    data["run"].update(duration_s=0.5, rate_hz=5000.0)
    config = validate(data)
    eye = run_config(config)["eye/joint_states"]
    theta = [math.degrees(s.position) for s in eye]
    omega = [math.degrees(s.velocity) for s in eye]
    onset = next(k for k, w in enumerate(omega) if abs(w) > 30.0)
    assert max(abs(t - start) for t in theta[:onset]) < 0.01           # still before
    assert abs(theta[onset + int(0.15 / config.dt)] - end) <= MAX_FINAL_ERROR_DEG
    beyond = max((t - end) * math.copysign(1.0, end - start) for t in theta[onset:])
    assert beyond <= MAX_OVERSHOOT * abs(end - start)


def test_main_sequence_plot_without_any_saccade(tmp_path):
    """No amplitude made a saccade (e.g. cns.latency_s beyond the window): the plot shows
    the norms alone instead of failing on an empty list."""
    from muscle_ros.tools.saccades import plot_main_sequence
    assert plot_main_sequence([], tmp_path / "empty.png").stat().st_size > 10_000
