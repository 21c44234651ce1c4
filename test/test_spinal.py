"""The spinal segment (issue 11): its equations by hand, the reflex's velocity dependence
and latency, overlays and their bad input, the paper preset unchanged, and the segment in
the stepped graph equal to the offline loop to the bit."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from graphtools import REPO, cli, run_env, write_config
from muscle_ros.graph.config import resolve
from muscle_ros.graph.blocks import muscle_topics
from muscle_ros.graph.build import spinal_block
from muscle_ros.graph.schema import ConfigError, load, validate
from muscle_ros.graph.simulate import run, run_config
from muscle_ros.graph.spinal import SpinalSegmentBlock
from muscle_ros.graph.topology import Topology
from muscle_ros.tools import reflex

PRESET = REPO / "config/oculomotor.yaml"
SPINAL = REPO / "config/overlays/spinal.yaml"
PATHOLOGIES = ("spasticity", "hyperreflexia", "weakness", "delayed")


def segment(**kw):
    args = dict(name="m", antagonists=["a", "b"], ia_gain=0.5, reciprocal_gain=0.25,
                ib_gain=0.1, ia_delay_ms=2.0, reciprocal_delay_ms=3.0, ib_delay_ms=1.0,
                recruitment_threshold_pps=0.0, max_rate_pps=90.0, initial_alpha=7.0,
                dt=0.001)
    args.update(kw)
    return SpinalSegmentBlock(**args)


def inputs(descending, ia, a, b, ib):
    return {"descending": descending, "ia": ia, "antagonist.a": a, "antagonist.b": b, "ib": ib}


def test_segment_sums_its_pathways_through_their_delay_lines():
    """α_k = α_desc + g_Ia·Ia_{k−2} − g_rec·mean(Ia_a, Ia_b)_{k−3} − g_Ib·Ib_{k−1} with the
    delays in ticks of 1 ms, by hand."""
    block = segment()
    state = block.initial_state()
    assert block.initial_outputs(state) == {"alpha": 7.0}
    sequence = [inputs(40.0, 10.0 * k, 20.0 * k, 40.0 * k, 5.0 * k) for k in range(1, 7)]
    got = []
    for x in sequence:
        state, out = block.step(state, x, 0.001)
        got.append(out["alpha"])
    for k, alpha in enumerate(got):          # the k-th step (0-based); lines start at 0
        ia = 10.0 * (k - 1) if k >= 2 else 0.0
        rec = 30.0 * (k - 2) if k >= 3 else 0.0   # mean of 20 k and 40 k
        ib = 5.0 * k if k >= 1 else 0.0
        want = max(40.0 + 0.5 * ia - 0.25 * rec - 0.1 * ib, 0.0)
        assert alpha == pytest.approx(min(want, 90.0), abs=1e-12), k


def test_pool_rate_threshold_ceiling_and_bad_input():
    block = segment(ia_delay_ms=0.0, reciprocal_delay_ms=0.0, ib_delay_ms=0.0,
                    recruitment_threshold_pps=8.0)
    s = block.initial_state()
    s, out = block.step(s, inputs(7.9, 0.0, 0.0, 0.0, 0.0), 0.001)
    assert out["alpha"] == 0.0                                # below recruitment
    s, out = block.step(s, inputs(8.0, 0.0, 0.0, 0.0, 0.0), 0.001)
    assert out["alpha"] == 8.0
    s, out = block.step(s, inputs(80.0, 100.0, 0.0, 0.0, 0.0), 0.001)
    assert out["alpha"] == 90.0                               # 130 → the ceiling
    s, out = block.step(s, inputs(10.0, 0.0, 200.0, 200.0, 0.0), 0.001)
    assert out["alpha"] == 0.0                                # inhibited below zero
    s, out = block.step(s, inputs(math.nan, -5.0, 0.0, 0.0, math.inf), 0.001)
    assert out["alpha"] == 10.0                               # NaN → last 10; −5 → 0; inf → 0
    assert s.counters.rejected == 2 and s.counters.clamped == 1


def test_segments_sit_between_the_cns_and_the_muscles():
    config = load(PRESET, [SPINAL])
    topology = Topology(config)
    kinds = [n.kind for n in topology.nodes]
    assert kinds.count("spinal") == len(config.muscles)
    for m in ("medial_rectus", "lateral_rectus"):
        assert topology.publisher[f"/{m}/alpha"] == f"{m}_spinal"
        assert topology.publisher[f"/{m}/alpha_descending"] == "cns"
        assert f"{m}_spinal" in topology.readers[f"/{m}/spindle_ia"]
    block = spinal_block(config, "medial_rectus")
    assert list(block.antagonists) == ["antagonist.lateral_rectus"]
    assert block.delays == (1, 2, 2)                           # ms at 1 kHz


def test_tendon_organs_inhibit_their_own_pool():
    """With gto.enabled the segment reads /<muscle>/gto_ib: during a ramp stretch the pool
    fires less with g_Ib > 0 than with g_Ib = 0, never more."""
    base = resolve(PRESET, [SPINAL])
    alphas = []
    for gain in (0.0, 0.05):
        data = base.as_dict()
        data["gto"]["enabled"] = True
        data["spinal"]["ib_gain"] = gain
        config = reflex.stretch_config(validate(data), "medial_rectus", "ramp", 0.05, 1.0, True)
        assert "medial_rectus_spinal" in Topology(config).readers["/medial_rectus/gto_ib"]
        alphas.append(np.array(run_config(config)["medial_rectus/alpha"]))
    free, inhibited = alphas
    assert np.all(inhibited <= free) and np.any(inhibited < free)


def test_paper_preset_unchanged():
    """No segment in the paper preset, and its run equals the reference of commit 4677d9a
    (θ, both α and one II rate, every 50th tick of the 30 s run).

    Bit-identity holds on any x86 CPU because the paper preset's step path is scalar: Python
    float arithmetic and libm's math.exp/expm1 (models/elementwise.py; the eye has no
    stiffness, so no expm), no BLAS or LAPACK call and no numpy ufunc per tick. Checked by
    hand: a profile of run_config shows only math.exp, math.expm1 and builtins per tick; the
    run is cmp-identical under OPENBLAS_CORETYPE=Prescott/Sandybridge, numpy's AVX2/FMA3
    loops disabled and glibc's exp_avx/sse2 instead of exp_fma (GLIBC_TUNABLES)."""
    config = load(PRESET)
    assert "spinal" not in {n.kind for n in Topology(config).nodes}
    reference = json.loads((REPO / "test/data/paper_reference.json").read_text())
    trace = run_config(config)
    every = reference["every"]
    got = {"theta": [s.position for s in trace["eye/joint_states"]],
           "medial_rectus_alpha": trace["medial_rectus/alpha"],
           "lateral_rectus_alpha": trace["lateral_rectus/alpha"],
           "medial_rectus_ii": trace["medial_rectus/spindle_ii"]}
    for key, values in reference["columns"].items():
        assert got[key][::every] == values, key


def test_reflex_grows_with_velocity_and_has_the_loop_latency(tmp_path):
    """Segment on minus off: the peak reflex force grows with stretch velocity until the
    pool saturates; the latency is the loop's: afferent 9 + Ia 1 + efferent 9 ms plus one
    tick per edge (eye → muscle → spindle → segment → muscle: 4 ms at 1 kHz) = 23 ms."""
    config = resolve(PRESET, [SPINAL])
    report = reflex.write_report(config, [0.25, 0.5, 1.0], tmp_path)
    peaks = [r["peak_reflex_force"] for r in report["ramps"]]
    assert peaks[0] > 0 and peaks[0] < peaks[1] < peaks[2]
    assert all(r["reflex_latency_ms"] == pytest.approx(23.0) for r in report["ramps"])
    listed = json.loads((tmp_path / "reflex.json").read_text())
    assert [set(r) for r in listed] == [{"velocity_L0_per_s", "peak_reflex_force",
                                         "reflex_latency_ms"}] * 3
    assert report["tap"]["reflex_latency_ms"] == pytest.approx(23.0)
    for png in ("reflex_velocity.png", "reflex_tap.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def test_a_delay_the_rate_cannot_resolve_is_one_line_and_exit_2(tmp_path, ros_env):
    result = cli(["simulate", PRESET, "--overlay", SPINAL, "--rate", "200", "--out",
                  tmp_path / "x.csv"], ros_env)
    assert result.returncode == 2
    assert result.stdout.strip().splitlines() == [
        f"error: {PRESET} + {SPINAL} + the command line (--rate 200): spinal.ia_delay_ms: 1 ms is not a whole number of 5 ms "
        f"ticks (run.rate_hz 200); the segment's loop needs a rate that resolves it, e.g. "
        f"--rate 1000"]


def test_reflex_needs_the_segment():
    with pytest.raises(ConfigError, match="spinal.enabled is false"):
        reflex.write_report(load(PRESET), [1.0], "unused")


def test_overlays_apply_in_order_and_by_muscle(tmp_path):
    first = tmp_path / "a.yaml"
    first.write_text("spinal: {enabled: true, ia_gain: 2.0}\nmuscles: {'*': {max_force: 0.5}}\n")
    second = tmp_path / "b.yaml"
    second.write_text("spinal: {ia_gain: 3.0}\nmuscles: {lateral_rectus: {max_force: 0.8}}\n")
    config = load(PRESET, [first, second])
    assert config.spinal["enabled"] and config.spinal["ia_gain"] == 3.0
    assert [m["max_force"] for m in config.muscles] == [0.5, 0.8]
    assert config.source.endswith("a.yaml + " + str(second))
    for name in PATHOLOGIES:                    # every shipped overlay validates on the paper's
        load(PRESET, [SPINAL, REPO / f"config/overlays/{name}.yaml"])
    # the human preset's α are motoneuron-pool rates in spikes/s: the segment refuses them
    with pytest.raises(ConfigError, match="spinal.enabled: the spinal segment sums rates"):
        load(REPO / "config/oculomotor_human.yaml", [SPINAL])


@pytest.mark.parametrize("text, message", [
    ("spinal: {ia_delay_ms: -1.0}", "spinal.ia_delay_ms: -1.0 is not in [0, 200] ms"),
    ("spinal: {ia_gain: 6.0}", "spinal.ia_gain: 6.0 is not in [0, 5]"),
    ("spinal: {ia_gian: 1.0}", "spinal.ia_gian: unknown key"),
    ("spine: {enabled: true}", "spine: unknown section"),
    ("muscles: {superior_rectus: {max_force: 0.5}}", "superior_rectus: unknown muscle"),
])
def test_bad_overlay_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    """simulate, reflex and up refuse it: exit 2, one line (stdout and stderr together).
    In process (cli.main, what ``python -m muscle_ros.cli`` runs); the same through a real
    process in test_bad_overlay_through_a_process."""
    from muscle_ros.cli import main
    overlay = tmp_path / "bad.yaml"
    overlay.write_text(text + "\n")
    for command in (["simulate", PRESET, "--overlay", overlay, "--out", tmp_path / "x.csv"],
                    ["reflex", PRESET, "--overlay", overlay, "--out", tmp_path / "r"],
                    ["up", PRESET, "--overlay", overlay]):
        with pytest.raises(SystemExit) as exit_:
            main(list(map(str, command)))
        out, err = capsys.readouterr()
        assert exit_.value.code == 2, (command, out, err)
        lines = (out + err).strip().splitlines()
        assert len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "r").exists()


def test_bad_overlay_through_a_process(tmp_path, ros_env):
    """The three commands as processes (the three at once): exit 2, one line."""
    overlay = tmp_path / "bad.yaml"
    overlay.write_text("spinal: {ia_gian: 1.0}\n")
    procs = [subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", *map(str, command)],
                              env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True)
             for command in (["simulate", PRESET, "--overlay", overlay, "--out", tmp_path / "x"],
                             ["reflex", PRESET, "--overlay", overlay, "--out", tmp_path / "r"],
                             ["up", PRESET, "--overlay", overlay])]
    for proc in procs:
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode == 2, (proc.args, out)
        lines = out.strip().splitlines()
        assert len(lines) == 1 and "spinal.ia_gian: unknown key" in lines[0], lines


@pytest.mark.ros
def test_spinal_overlay_in_the_graph_equals_offline(tmp_path, ros_env):
    """The spinal overlay (1 kHz, conduction delays, a segment per muscle), stepped with a
    process per node and recorded: α, descending α and force equal offline to the bit.
    0.3 s (300 ticks): the target steps at 0.1 s and the segment's α differs from the
    descending one on 176 ticks, as many as the comparison needs."""
    config = write_config(tmp_path, duration=0.3, run={"rate_hz": 1000.0},
                          cns={"targets": [[0.0, 0.0], [0.1, 0.05]]})
    bag = tmp_path / "bag"
    result = cli(["up", config, "--overlay", SPINAL, "--record", bag], run_env(ros_env, tmp_path))
    assert result.returncode == 0, result.stdout
    from muscle_ros.bag import read_bag
    c = load(config, [SPINAL])
    trace = run_config(c)
    recorded = read_bag(bag)
    for m in ("medial_rectus", "lateral_rectus"):
        t = muscle_topics(m)
        for topic in (t["alpha"], f"{m}/alpha_descending"):
            assert [msg.data for _, msg in recorded[f"/{topic}"]] == trace[topic], topic
        force = [msg.effort[0] for _, msg in recorded[f"/{t['state']}"]]
        assert force == [s.effort for s in trace[t["state"]]]
    alpha = np.array(trace["medial_rectus/alpha"])
    assert np.any(alpha != np.array(trace["medial_rectus/alpha_descending"]))   # it acts


@pytest.mark.ros
def test_reflex_demo_in_the_graph_equals_offline(tmp_path, ros_env):
    result = cli(["reflex", PRESET, "--overlay", SPINAL, "--velocities", "2", "--graph",
                  "--out", tmp_path], run_env(ros_env, tmp_path), timeout=300)
    assert result.returncode == 0, result.stdout
    assert "graph run equals offline: [True]" in result.stdout
    assert (tmp_path / "bag_0" / "metadata.yaml").exists()


@pytest.mark.ros
def test_a_realtime_segment_holds_and_names_an_input_that_stops(tmp_path):
    """Realtime, alone: its inputs arrive, then the Ia topic stops; the segment keeps
    stepping on the last Ia and names the topic."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64
    from muscle_ros.nodes.block_node import SILENT_S, BlockNode
    path = write_config(tmp_path, run={"mode": "realtime", "rate_hz": 200.0},
                        spinal={"enabled": True, "ia_delay_ms": 0.0, "reciprocal_delay_ms": 0.0,
                                "ib_delay_ms": 0.0})
    rclpy.init(args=["test", "--ros-args", "-p", f"config:={path}", "-p",
                     "muscle:=medial_rectus"])
    try:
        node = BlockNode("spinal")
        source = rclpy.create_node("source")
        pubs = {key: source.create_publisher(Float64, port.topic, 10)
                for key, port in node.block.inputs.items() if port.default is None}
        alpha = []
        source.create_subscription(Float64, "medial_rectus/alpha",
                                   lambda m: alpha.append(m.data), 10)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.add_node(source)

        def spin_for(seconds, publish, until=lambda: False):
            end = time.monotonic() + seconds
            while time.monotonic() < end and not until():
                for key, pub in pubs.items():
                    if key in publish:
                        pub.publish(Float64(data={"descending": 50.0, "ia": 40.0}.get(key, 0.0)))
                executor.spin_once(timeout_sec=0.005)

        stepping = 50.0 + 0.1 * 40.0                      # α = α_desc + g_Ia·Ia
        spin_for(60.0, set(pubs), until=lambda: alpha and alpha[-1] == pytest.approx(stepping))
        heard = len(alpha)
        assert heard and alpha[-1] == pytest.approx(stepping)
        spin_for(SILENT_S + 1.0, set(pubs) - {"ia"})
        assert node.silent == {"ia"}
        assert len(alpha) > heard and all(a == pytest.approx(stepping) for a in alpha[heard:])
        spin_for(5.0, set(pubs), until=lambda: not node.silent)
        assert node.silent == set()
    finally:
        rclpy.try_shutdown()


@pytest.mark.ros
def test_a_controller_of_your_own_drives_the_segments(tmp_path, spawn, ros_env):
    """``--controller none`` and a user's α-only controller (test_ros_native's): with
    ``spinal.enabled`` its α go to ``alpha_descending`` and the run equals offline."""
    from graphtools import run_alpha_only_controller
    from muscle_ros.bag import read_bag
    from muscle_ros.graph.build import in_controller_slot
    config = write_config(tmp_path, duration=0.25, run={"controller": "none", "rate_hz": 1000.0},
                          spinal={"enabled": True})
    bag, AlphaOnly = run_alpha_only_controller(spawn, run_env(ros_env, tmp_path), config,
                                               tmp_path)
    c = load(config)
    trace = run([n.block for n in Topology(c).nodes] + [in_controller_slot(c, AlphaOnly(c))],
                c.steps, c.dt)
    recorded = read_bag(bag)
    for topic in ("medial_rectus/alpha_descending", "medial_rectus/alpha"):
        assert [m.data for _, m in recorded[f"/{topic}"]] == trace[topic], topic
    assert set(trace["medial_rectus/alpha_descending"]) == {70.0}


def test_simulate_csv_has_the_descending_commands(tmp_path):
    from muscle_ros.graph.simulate import write_csv
    config = load(PRESET, [SPINAL])
    trace = run([n.block for n in Topology(config).nodes], 100, config.dt)
    path = write_csv(trace, ["medial_rectus", "lateral_rectus"], config.dt, tmp_path / "s.csv")
    header, *body = path.read_text().splitlines()
    assert header.split(",")[-2:] == ["medial_rectus_alpha_descending",
                                      "lateral_rectus_alpha_descending"]
    assert [float(r.split(",")[-1]) for r in body] == trace["lateral_rectus/alpha_descending"]
