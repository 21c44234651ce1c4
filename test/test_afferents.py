"""Issue 10: records, calibration, extended spindle, GTO, spike trains, fused CNS."""
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from muscle_ros.graph.blocks import GtoBlock, JointSample, SpikingBlock
from muscle_ros.graph.build import cns_block, spindle_block
from muscle_ros.graph.topology import Topology
from muscle_ros.graph.schema import validate
from muscle_ros.graph.simulate import run_config
from muscle_ros.models.calibrate import DEFAULT_FIT, calibrate, design, shipped_output, target
from muscle_ros.models.gto import GolgiTendonOrgan
from muscle_ros.models.records import RecordError, load_records, read_csv, shipped_directory
from muscle_ros.models.spikes import SpikeTrain
from muscle_ros.models.spindle import (FEATURES, ExtendedSpindle, ExtendedSpindleParams,
                                       SpindleIa, SpindleII, features, params_from_dict, relax)

REPO = Path(__file__).resolve().parents[1]
SHIPPED = json.loads(shipped_output().read_text())

# ------------------------------------------------------------------ extended spindle

SIMPLE = ExtendedSpindleParams("ia", 0.5, 0.1, 1.0, rest=(10.0, 20.0, 30.0),
                               length=(100.0, 0.0, 0.0), velocity=(40.0, 0.0, 0.0),
                               velocity_length=(200.0, 0.0, 0.0),
                               relax_fast=(50.0, 0.0, 0.0), relax_slow=(5.0, 0.0, 0.0))


def test_extended_step_by_hand():
    m = ExtendedSpindle(SIMPLE)
    s = m.initial_state()                              # rest, no drive
    s, y = m.step(s, 1.05, 0.25, 0.0, 0.0, 0.01)
    # u = 0.25^0.5 = 0.5, memories follow u at once:
    # y = 10 + 100·0.05 + (40 + 200·0.05)·0.5 + 50·0.5 + 5·0.5 = 67.5
    assert y == pytest.approx(67.5, abs=1e-12)
    assert (s.relax_fast, s.relax_slow) == (0.5, 0.5)   # u held: no decay during a stretch
    # hold: u = 0, the memories decay from 0.5 by e^(−dt/τ) per step
    s, y = m.step(s, 1.08, 0.0, 0.0, 0.0, 0.01)
    assert y == pytest.approx(10 + 100 * 0.08 + 50 * 0.5 + 5 * 0.5, rel=1e-12)
    assert s.relax_fast == pytest.approx(0.5 * math.exp(-0.1), rel=1e-12)
    assert s.relax_slow == pytest.approx(0.5 * math.exp(-0.01), rel=1e-12)
    _, y = m.step(s, 1.08, 0.0, 0.0, 0.0, 0.01)
    assert y == pytest.approx(18 + 25 * math.exp(-0.1) + 2.5 * math.exp(-0.01), rel=1e-12)
    # a slower stretch (u = 0.1 < decayed memory) does not reset the memory, a faster one does
    s2, _ = m.step(s, 1.08, 0.01, 0.0, 0.0, 0.01)
    assert s2.relax_fast == pytest.approx(0.5 * math.exp(-0.2), rel=1e-12)
    s3, _ = m.step(s, 1.08, 1.0, 0.0, 0.0, 0.01)
    assert (s3.relax_fast, s3.relax_slow) == (1.0, 1.0)
    # drives: γ = 60 pps = Ω → activation ½ at steady state; rest gain 10 + 20·½ + 30·½
    s = m.initial_state(60.0, 60.0)
    assert (s.act_dynamic, s.act_static) == (pytest.approx(0.5), pytest.approx(0.5))
    _, y = m.step(s, 1.0, 0.0, 60.0, 60.0, 0.01)
    assert y == pytest.approx(35.0)


def test_relax_memory_by_hand():
    assert relax(0.0, 0.3, 0.5) == 0.3                 # attack: follows u
    assert relax(0.8, 0.3, 0.5) == 0.4                 # release: 0.8·0.5 > 0.3
    assert relax(0.4, 0.3, 0.5) == 0.3                 # decayed below u: follows u
    assert relax(0.4, -0.2, 0.5) == -0.2               # the other sign: follows u
    assert relax(-0.8, -0.3, 0.5) == -0.4              # shortening memory releases too
    assert relax(0.8, 0.0, 1.0) == 0.8                 # decay 1: its value at the step start


def test_extended_never_negative_or_nan():
    m = ExtendedSpindle(SIMPLE)
    s, y = m.step(m.initial_state(), 0.5, -2.0, 0.0, 0.0, 0.01)        # shortening: clipped
    assert y == 0.0
    _, y = m.step(m.initial_state(), float("nan"), 0.0, 0.0, 0.0, 0.01)
    assert y == 0.0


def test_vectorized_features_match_the_step():
    """features() (the fit) and step() (the graph) are the same recursion."""
    p = params_from_dict(SHIPPED["models"]["ia"])
    dt = 1e-3
    t = np.arange(2000) * dt
    L_dot = np.select([(t >= 0.5) & (t < 1.0), (t >= 1.2) & (t < 1.4), (t >= 1.6) & (t < 1.8)],
                      [0.1, 0.6, -0.5], 0.0)           # slow and fast stretch, then shortening
    L = 0.95 + np.concatenate(([0.0], np.cumsum(L_dot[:-1]) * dt))
    phi = features(p, L, L_dot, dt)
    for gamma_dynamic in (0.0, 70.0):                   # drives held: activations constant
        a_d = ExtendedSpindle(p).initial_state(gamma_dynamic).act_dynamic
        expected = np.maximum(np.array(p.gains(a_d, 0.0)) @ phi, 0.0)
        got = ExtendedSpindle(p).response(t, L, L_dot, gamma_dynamic)
        # a 6-term dot product (BLAS) against the stepped sum: rounding ≤ 6u Σ|g φ| ≈ 1e-12 pps
        assert np.max(np.abs(got - expected)) < 1e-9
        assert np.all(got[1650:1800] == 0.0)            # shortening silences the Ia


def test_calibrated_classmethods_take_normalized_length():
    t = np.arange(0, 3, 1e-3)
    L = np.where(t < 1, 0.95, np.minimum(0.95 + 0.66 * (t - 1), 1.08))
    L_dot = np.where((t >= 1) & (L < 1.08), 0.66, 0.0)
    for cls in (SpindleIa, SpindleII):
        y = cls.calibrated().response(t, L, L_dot, gamma_dynamic=0.0, gamma_static=0.0)
        assert y.shape == t.shape and np.all(np.isfinite(y)) and np.all(y >= 0)
        assert y[-1] > y[500]                            # longer → faster in the hold
    ia = SpindleIa.calibrated()
    assert (ia.response(t, L, L_dot, gamma_static=70.0)[500]
            > ia.response(t, L, L_dot)[500])             # γ_static raises the resting rate


# ------------------------------------------------------------------ records


def _write(tmp, csv_text, desc="records:\n  a.csv: {afferent: ia, velocity: 0.1, ramp_start_s: "
           "1.0, length_start: 0.95, length_end: 1.08, gamma_dynamic: 0, gamma_static: 0}\n"):
    (tmp / "a.csv").write_text(csv_text)
    (tmp / "records.yaml").write_text(desc)
    return tmp


def test_unsorted_times_name_file_and_line(tmp_path):
    _write(tmp_path, "0.0,1\n0.2,2\n0.1,3\n")
    with pytest.raises(RecordError, match=r"a\.csv:3: time 0\.1 s is not after"):
        load_records(tmp_path)


def test_nan_rate_names_file_and_line(tmp_path):
    _write(tmp_path, "t,rate\n0.0,1\n0.1,nan\n")
    with pytest.raises(RecordError, match=r"a\.csv:3: rate is not finite"):
        load_records(tmp_path)


def test_missing_ramp_description(tmp_path):
    _write(tmp_path, "0.0,1\n0.1,2\n", "records:\n  b.csv: {afferent: ia}\n  a.csv: "
           "{afferent: ia, velocity: 0.1}\n")
    with pytest.raises(RecordError, match=r"records\.yaml:2: b\.csv: missing ramp description"):
        load_records(tmp_path)
    _write(tmp_path, "0.0,1\n0.1,2\n", "records: {}\n")
    with pytest.raises(RecordError, match=r"a\.csv: no ramp description"):
        load_records(tmp_path)


def test_shipped_records_cr_line_endings_and_provenance():
    assert b"\n" not in (shipped_directory() / "Figure3e.csv").read_bytes()
    t, rate = read_csv(shipped_directory() / "Figure3e.csv", digitized=True)
    assert len(t) == 29 and np.all(np.diff(t) >= 0)
    records = load_records(shipped_directory())
    assert len(records) == 12
    assert sum(r.afferent == "ia" for r in records) == 9
    assert "Apache" in (shipped_directory() / "README.md").read_text()


# ------------------------------------------------------------------ calibration


FTOL = 1e-8
"""scipy.optimize.least_squares' default ftol, the one calibrate.fit runs with."""
SHAPE = ("exponent", "tau_fast_s", "tau_slow_s")


def _fit_residual(p, records):
    """What calibrate.fit minimizes: design · gains − rate, each record weighted 1/√n."""
    gains = np.array([g for name in FEATURES for g in getattr(p, name)])
    return np.concatenate([(design(p, r) @ gains - r.rate) / math.sqrt(len(r.t))
                           for r in records])


def _fit_jacobian(p, records):
    """∂f/∂θ, θ = (shape, gains): central differences in the shape, the design in the gains."""
    from dataclasses import replace
    columns = []
    for name in SHAPE:
        x = getattr(p, name)
        h = 1e-6 * x
        columns.append((_fit_residual(replace(p, **{name: x + h}), records)
                        - _fit_residual(replace(p, **{name: x - h}), records)) / (2 * h))
    A = np.concatenate([design(p, r) / math.sqrt(len(r.t)) for r in records])
    return np.column_stack(columns + list(A.T))


def _theta(p):
    return np.array([getattr(p, n) for n in SHAPE] + [g for n in FEATURES for g in getattr(p, n)])


def test_calibration_reproduces_the_shipped_parameters():
    """The fit again, to the optimizer's resolution (OpenBLAS kernels differ by CPU, and a
    least-squares solve sits inside every cost evaluation): least_squares stopped on ftol
    (status 2), the last step lowered F = ½‖f‖² by less than ftol·F, so we take each fit to be
    within ftol·F of the minimum, i.e. ‖J δθ‖ ≤ √(2 ftol F) (F quadratic there); two fits lie
    within ρ = 2√(2 ftol F) of each other. Each parameter's allowance is that ellipsoid's
    half-width ρ √((JᵀJ)⁻¹)_ii (here ≈ 1e-3 of the gains; the kernels Haswell, Sandybridge,
    Prescott, Zen move them by < 4e-4 of it), each record's RMSE by ρ ‖J_r L⁻ᵀ‖ (JᵀJ = LLᵀ)
    plus the two roundings to 1e-3 pps of the JSON."""
    records = load_records(shipped_directory())
    doc = calibrate(records)
    for afferent in ("ia", "ii"):
        assert SHIPPED["fit"][afferent]["status"] == 2                   # an ftol stop
        fitted = [r for r in records if r.afferent == afferent and r.name in DEFAULT_FIT]
        want = params_from_dict(SHIPPED["models"][afferent])
        got = params_from_dict(doc["models"][afferent])
        fixed = {k: v for k, v in SHIPPED["models"][afferent].items() if not isinstance(
            v, list) and k not in SHAPE}                                  # not fitted
        assert {k: doc["models"][afferent][k] for k in fixed} == fixed
        f = _fit_residual(want, fitted)
        rho = 2 * math.sqrt(2 * FTOL * (0.5 * f @ f))
        J = _fit_jacobian(want, fitted)
        live = np.any(J != 0.0, axis=0)                                   # gains without data: 0
        np.testing.assert_array_equal(_theta(got)[~live], 0.0)
        np.testing.assert_array_equal(_theta(want)[~live], 0.0)
        J = J[:, live]
        half = rho * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))
        assert np.all(np.abs(_theta(got)[live] - _theta(want)[live]) <= half), afferent
        assert np.linalg.norm(_fit_residual(got, fitted) - f) <= rho
        L_inv = np.linalg.inv(np.linalg.cholesky(J.T @ J))
        for r, mine, shipped in zip(records, doc["scores"], SHIPPED["scores"]):
            assert mine["record"] == shipped["record"] == r.name
            if r.afferent != afferent:
                continue
            J_r = _fit_jacobian(want, [r])[:, live]
            sensitivity = np.linalg.norm(J_r @ L_inv.T, 2)
            assert abs(mine["rmse_pps"] - shipped["rmse_pps"]) <= rho * sensitivity + 1e-3 + 1e-12
            assert mine["met"] == shipped["met"], r.name


SCORES = {s["record"]: s for s in SHIPPED["scores"]}
ROUNDED = 5e-4 + 1e-9
"""The JSON's scores are rounded to 1e-3 pps (calibrate.py), plus float representation."""


def _rmse_shipped(name):
    from muscle_ros.models.calibrate import rmse
    record = next(r for r in load_records(shipped_directory()) if r.name == name)
    return rmse(params_from_dict(SHIPPED["models"][record.afferent]), record), record


@pytest.mark.parametrize("name", [
    name if SCORES[name]["met"] else pytest.param(name, marks=pytest.mark.xfail(
        strict=True, reason=f"{name}: RMSE {SCORES[name]['rmse_pps']} pps > target "
                            f"{SCORES[name]['target_pps']:g} (docs/afferents.md)"))
    for name in sorted(SCORES)])
def test_rmse_target(name):
    """Issue 10 targets: Ia 15 pps (no drive) / 20 pps (γ), II 10 pps. The records the
    shipped JSON marks as missed are strict xfails (marks built from the JSON): if one
    starts meeting its target, its xfail fails until the JSON and docs/afferents.md say so."""
    e, record = _rmse_shipped(name)
    assert e <= target(record)


def test_rmse_table_of_the_docs_is_the_shipped_json():
    """docs/afferents.md § RMSE on every record: every row is the shipped JSON's score (to
    the table's 0.01 pps), role, target and met/missed, and the JSON's score is the shipped
    models' RMSE on the record now."""
    text = (REPO / "docs/afferents.md").read_text()
    section = text[text.index("### RMSE on every record"):]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines()[:60] if line.startswith("| ") and
            line.split("|")[1].strip() in {s["panel"] for s in SHIPPED["scores"]}]
    by_panel = {s["panel"]: s for s in SHIPPED["scores"]}
    assert [r[0] for r in rows] == [s["panel"] for s in SHIPPED["scores"]]
    for panel, drive, speed, role, _before, score, goal, met in rows:
        s = by_panel[panel]
        e, record = _rmse_shipped(s["record"])
        assert abs(e - s["rmse_pps"]) <= ROUNDED, s["record"]
        assert abs(float(score) - s["rmse_pps"]) <= 0.005 + 1e-9, panel
        assert drive.split(",")[0] == {"ia": "Ia", "ii": "II"}[s["afferent"]], panel
        assert float(speed) == s["velocity"] and role == s["role"], panel
        assert float(goal) == s["target_pps"] == target(record), panel
        assert met.startswith("met" if s["met"] else "**missed**"), panel
        if not s["met"] and "(by " in met:
            by = float(met.split("(by ")[1].rstrip(")"))
            assert abs(by - (s["rmse_pps"] - s["target_pps"])) <= 0.005 + 1e-9, panel
    met = sum(s["met"] for s in SHIPPED["scores"])
    assert f"{met} of {len(SHIPPED['scores'])} met" in section


def test_calibration_that_does_not_converge_writes_nothing(tmp_path):
    out = tmp_path / "x.json"
    proc = subprocess.run([sys.executable, "-m", "muscle_ros.cli", "calibrate", "--out",
                           str(out), "--max-evaluations", "2"], capture_output=True, text=True)
    assert proc.returncode == 2 and "did not converge" in proc.stderr
    assert not out.exists()


def test_calibrate_cli_bad_record_dir(tmp_path):
    shutil.copy(shipped_directory() / "Figure3a.csv", tmp_path / "Figure3a.csv")
    proc = subprocess.run([sys.executable, "-m", "muscle_ros.cli", "calibrate", "--data",
                           str(tmp_path), "--out", str(tmp_path / "x.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "no description file" in proc.stderr


# ------------------------------------------------------------------ GTO


def test_gto_static_map_and_dynamics():
    g = GolgiTendonOrgan()
    assert g.static_rate(4.0) == pytest.approx(60 * math.log(2))       # G_g ln(1 + F/G_f)
    s, y0 = g.step(g.initial_state(), 4.0, 1e-3)
    assert y0 == pytest.approx(1.7 * 60 * math.log(2))                 # H(∞) = 1.7
    for _ in range(60000):                                             # 60 s: DC gain 1
        s, y = g.step(s, 4.0, 1e-3)
    assert y == pytest.approx(60 * math.log(2), rel=1e-3)
    assert g.step(g.initial_state(), -1.0, 1e-3)[1] == 0.0
    assert g.step(s, float("nan"), 1e-3)[1] >= 0.0


def test_gto_step_response_in_houk_henneman_form():
    """A force step F gives r(F)·[1 + B e^(−bt) + C e^(−ct)] (Houk & Henneman 1967's form),
    with B = 17/30, b = 2 /s, C = 2/15, c = 0.2 /s worked out by hand from H(s)/40; exact
    at every tick (the states flow exactly with the force held)."""
    g, dt = GolgiTendonOrgan(), 0.01
    r, s = g.static_rate(2.0), g.initial_state()
    for k in range(1000):
        s, y = g.step(s, 2.0, dt)
        t = k * dt
        assert y == pytest.approx(r * (1 + 17 / 30 * math.exp(-2 * t)
                                       + 2 / 15 * math.exp(-0.2 * t)), rel=1e-12)


def test_gto_static_map_has_no_threshold_and_saturates():
    """Houk & Henneman 1967: absolute threshold < 0.1 g (≈ 1 mN); Stephens & Stauffer 1975:
    curvilinear, saturating (docs/afferents.md § Golgi tendon organ)."""
    g = GolgiTendonOrgan()
    assert g.static_rate(1e-3) > 0.0
    forces = np.linspace(0.0, 40.0, 401)
    rates = np.array([g.static_rate(F) for F in forces])
    assert np.all(np.diff(rates) > 0) and np.all(np.diff(rates, 2) < 0)


def test_gto_block_in_the_graph():
    config = validate({"gto": {"enabled": True}, "run": {"duration_s": 2.0}})
    blocks = [n.block for n in Topology(config).nodes]
    gtos = [b for b in blocks if isinstance(b, GtoBlock)]
    assert [b.outputs["ib"].topic for b in gtos] == ["medial_rectus/gto_ib",
                                                     "lateral_rectus/gto_ib"]
    assert gtos[0].inputs["state"].topic == "medial_rectus/state"
    trace = run_config(config)
    ib = np.array(trace["medial_rectus/gto_ib"])
    assert np.all(np.isfinite(ib)) and np.all(ib >= 0) and ib[-1] > 0


# ------------------------------------------------------------------ spikes


def test_spike_train_pure_and_seeded():
    train = SpikeTrain(0.064, seed=7, stream=3)
    s = train.initial_state()
    counts = []
    for _ in range(20000):
        s, c = train.step(s, 50.0, 1e-3)
        counts.append(c)
    assert abs(sum(counts) - 1000) <= 2                 # 20 s × 50 pps, regular train
    again = SpikeTrain(0.064, seed=7, stream=3)
    s2, c2 = again.step(again.initial_state(), 50.0, 1e-3)
    assert again.step(again.initial_state(), 50.0, 1e-3) == (s2, c2)   # pure
    other = SpikeTrain(0.064, seed=8, stream=3)
    assert other.initial_state() != train.initial_state()
    assert train.step(train.initial_state(), float("nan"), 1e-3)[1] == 0
    assert train.step(train.initial_state(), float("inf"), 1e-3)[1] == 0


def test_spike_cv():
    train = SpikeTrain(0.25, seed=1, stream=1)
    s, times = train.initial_state(), []
    for k in range(200000):
        s, c = train.step(s, 30.0, 1e-4)
        times += [k * 1e-4] * c
    isi = np.diff(times)
    assert isi.std() / isi.mean() == pytest.approx(0.25, abs=0.03)


def test_spiking_block_reproducible_and_resumable():
    config = validate({"spikes": {"enabled": True, "spike_topics": True},
                       "run": {"duration_s": 1.0}})
    a = run_config(config)
    b = run_config(config)
    assert a == b
    ia = np.array(a["medial_rectus/spindle_ia"])
    spikes = np.array(a["medial_rectus/spindle_ia_spikes"])
    assert np.array_equal(ia, spikes / config.dt) and np.all(ia >= 0)
    block = next(x for x in [n.block for n in Topology(config).nodes] if isinstance(x, SpikingBlock))
    state = block.initial_state()
    inputs = {"state": JointSample(0.5, 0.0, 0.3), "gamma": 0.0}
    for _ in range(50):
        state, _ = block.step(state, inputs, config.dt)
    assert block.step(state, inputs, config.dt) == block.step(state, inputs, config.dt)


# ------------------------------------------------------------------ spindle block, CNS


def test_spindle_block_model_selection_and_gamma_static():
    paper = spindle_block(validate({}), "medial_rectus")
    assert set(paper.inputs) == {"state", "gamma"}
    cal = spindle_block(validate({"spindle": {"model": "calibrated"}}), "medial_rectus")
    assert cal.inputs["gamma_static"].topic == "medial_rectus/gamma_static"
    assert cal.inputs["gamma_static"].default == 0.0
    assert cal.inputs["gamma"].topic == "medial_rectus/gamma"
    s = cal.initial_state()
    for sample in (JointSample(0.5, 0.0, 0.0), JointSample(float("nan"), float("inf"), 0.0),
                   JointSample(1.2, -3.0, 0.0)):
        s, out = cal.step(s, {"state": sample, "gamma": float("nan"), "gamma_static": 70.0},
                          0.005)
        assert all(math.isfinite(v) and v >= 0 for v in out.values())
    config = validate({"spindle": {"model": "calibrated"}, "run": {"duration_s": 2.0}})
    trace = run_config(config)   # no gamma_static publisher
    assert np.all(np.isfinite(trace["medial_rectus/spindle_ii"]))


def _fixation_error(config):
    trace = run_config(config)
    theta = np.array([s.position for s in trace["eye/joint_states"]])
    target_ = np.array(trace["cns/target"])
    t = np.arange(len(theta)) * config.dt
    ends = [t_ for t_, _ in config.cns["targets"][1:]] + [config.run["duration_s"]]
    return max(np.max(np.abs(theta - target_)[(t >= e - 2.0) & (t < e)]) for e in ends)


@pytest.mark.parametrize("estimator", ["spindle", "fused"])
def test_cns_holds_resting_inputs_before_any_valid_one(estimator):
    """NaN on every input at the first step: both estimators hold the target θ(0) and a
    resting eye's II rates (cns.py's docstring), so α stays near co-contraction (the fused
    one held zeros and commanded 0 / 90 pps)."""
    nan = float("nan")
    config = validate({"cns": {"estimator": estimator, "targets": [[0.0, 0.03]]},
                       "eye": {"initial_angle": 0.03}})
    block = cns_block(config)
    state, out = block.step(block.initial_state(), {k: nan for k in block.inputs}, config.dt)
    assert state.counters.rejected == 3
    assert [out[f"{m}.alpha"] for m in ("medial_rectus", "lateral_rectus")] == pytest.approx(
        [60.0, 60.0], abs=0.1)


def test_fused_cns_fixates_with_spike_noise():
    """Paper preset, spikes on (CV 0.25 Ia, 0.064 II, seed 0): the spindle-only decoder
    loses fixation, the fused estimator keeps it within 0.005 rad in the last 2 s
    before every target switch and before the end (docs/afferents.md)."""
    import yaml
    base = yaml.safe_load((REPO / "config/oculomotor.yaml").read_text())
    base["spikes"] = {"enabled": True}
    noisy = validate(base)
    assert _fixation_error(noisy) > 0.005
    base["cns"]["estimator"] = "fused"
    assert _fixation_error(validate(base)) <= 0.005


def test_a_calibration_of_ones_own_is_a_config_key(tmp_path):
    """spindle.calibration points the calibrated spindles at a `muscle-ros calibrate` JSON:
    the shipped file named explicitly steps bit for bit as the default; a file without the
    II model is one ConfigError naming key and file."""
    from muscle_ros.graph.schema import ConfigError
    base = {"spindle": {"model": "calibrated"}, "run": {"duration_s": 1.0},
            "muscles": [{"name": "medial_rectus", "direction": 1, "neutral_length": 1.0},
                        {"name": "lateral_rectus", "direction": -1, "neutral_length": 1.0}]}
    default = run_config(validate(base))
    named = run_config(validate({**base, "spindle": {"model": "calibrated",
                                                     "calibration": str(shipped_output())}}))
    assert default["medial_rectus/spindle_ii"] == named["medial_rectus/spindle_ii"]
    ia_only = tmp_path / "ia.json"
    document = json.loads(shipped_output().read_text())
    document["models"] = {"ia": document["models"]["ia"]}
    ia_only.write_text(json.dumps(document))
    with pytest.raises(ConfigError, match=rf"spindle.calibration: {ia_only}: no ii model"):
        Topology(validate({**base, "spindle": {"model": "calibrated",
                                               "calibration": str(ia_only)}}))
