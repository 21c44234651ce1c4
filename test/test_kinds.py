"""The node-kind records (graph/kinds.py) drive every table: a toy kind added in one place
(:data:`TOY`, its block and its record) runs offline and in the stepped graph.

The toy reaches other processes (``muscle-ros simulate``, the bring-up's nodes) as a
package outside muscle_ros would: an entry point of group ``muscle_ros.kinds`` naming the
module that registers it.
"""
from __future__ import annotations

import csv
import dataclasses
import importlib
import json
import sys

import numpy as np
import pytest

from graphtools import DT, MUSCLES, cli, write_config
from muscle_ros.bag import read_bag
from muscle_ros.graph import kinds as registry
from muscle_ros.graph.blocks import SCALAR, Port
from muscle_ros.graph.kinds import BlockContractError, NodeKind, check_block
from muscle_ros.graph.schema import load, validate
from muscle_ros.graph.topology import Topology

TOY = '''
"""A toy node kind: per muscle, the impulse of its force, I_k = I_(k-1) + F_(k-1) dt."""
from muscle_ros.graph.blocks import JOINT, SCALAR, Port, muscle_topics
from muscle_ros.graph.kinds import register_kind


class ImpulseBlock:
    """The impulse of one muscle's force [F_o s]."""

    def __init__(self, muscle):
        self.name = f"{muscle}_impulse"
        self.inputs = {"state": Port(muscle_topics(muscle)["state"], JOINT)}
        self.outputs = {"impulse": Port(f"{muscle}/impulse", SCALAR)}

    def initial_state(self):
        return 0.0

    def initial_outputs(self, state):
        return {"impulse": state}

    def step(self, state, inputs, dt):
        state = state + inputs["state"].effort * dt
        return state, {"impulse": state}


@register_kind("impulse", per_muscle=True, order=35, keys=("run.mode", "run.rate_hz"),
               columns={"impulse": "{m}/impulse"})
def impulse_block(config, muscle):
    return ImpulseBlock(muscle)
'''


def install_toy(root):
    """TOY as module ``toy_impulse`` under ``root``, with the entry point that names it."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "toy_impulse.py").write_text(TOY)
    info = root / "toy_impulse-0.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-impulse\nVersion: 0\n")
    (info / "entry_points.txt").write_text("[muscle_ros.kinds]\nimpulse = toy_impulse\n")
    return root


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """TOY registered in this process, into a copy of the registry undone afterwards."""
    registry.kinds()                                     # the built-in kinds first
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.syspath_prepend(str(install_toy(tmp_path / "plugin")))
    sys.modules.pop("toy_impulse", None)
    module = importlib.import_module("toy_impulse")
    yield module
    sys.modules.pop("toy_impulse", None)


def test_the_records_give_the_topology_and_the_executables():
    names = [k.name for k in registry.kinds()]
    assert names == ["target", "cns", "muscle", "spindle", "spinal", "gto", "eye"]
    config = validate({"gto": {"enabled": True}, "spinal": {"enabled": True}})
    nodes = [(n.kind, n.muscle) for n in Topology(config).nodes]
    assert nodes == [("target", None), ("cns", None),
                     *[(k, m) for m in MUSCLES for k in ("muscle", "spindle", "spinal", "gto")],
                     ("eye", None)]
    from muscle_ros.nodes.block_node import executables
    assert executables() == [n for n in names if n != "target"]


def test_a_toy_kind_in_one_place_reaches_every_table(toy):
    from muscle_ros.graph.simulate import columns, run_config
    from muscle_ros.nodes import block_node, parameters
    config = validate({})
    topology = Topology(config)
    assert [n.name for n in topology.nodes] == [
        "target", "cns", *[f"{m}{s}" for m in MUSCLES for s in ("", "_spindle", "_impulse")],
        "eye"]
    assert topology.publisher["/medial_rectus/impulse"] == "medial_rectus_impulse"
    assert list(parameters.fields("impulse")) == ["run.mode", "run.rate_hz"]
    assert callable(block_node.impulse) and "impulse" in block_node.executables()
    trace = run_config(config)
    assert [c for c in columns([m for m in MUSCLES], trace) if "impulse" in c] == [
        f"{m}_impulse" for m in MUSCLES]
    force = trace["medial_rectus/state"]
    impulse = 0.0
    for k, value in enumerate(trace["medial_rectus/impulse"]):
        assert value == impulse
        impulse += force[k].effort * config.dt


def test_a_block_that_breaks_the_contract_is_one_clear_error():
    class NoOutputs:
        name, inputs, outputs = "x", {}, {}

        def initial_state(self):
            return None

        def initial_outputs(self, state):
            return {}

        def step(self, state, inputs, dt):
            return state, {}

    class WrongKeys(NoOutputs):
        outputs = {"y": Port("x/y", SCALAR)}

    with pytest.raises(BlockContractError, match="'toy'.*NoOutputs.*no output"):
        check_block("toy", NoOutputs())
    with pytest.raises(BlockContractError, match=r"initial_outputs gives \[\] for the outputs"):
        NodeKind("toy", lambda config: WrongKeys(), keys=(), order=0).make(validate({}))
    with pytest.raises(BlockContractError, match="lacks step"):
        check_block("toy", type("NoStep", (), {"name": "x", "inputs": {}, "outputs": {},
                                               "initial_state": lambda s: 0,
                                               "initial_outputs": lambda s, x: {}})())


def test_what_is_ours():
    """One rule: a topic is ours when a node of the graph publishes it; with a controller
    not ours, its α is neither ours nor guarded."""
    ours = Topology(validate({}))
    theirs = Topology(validate({"run": {"controller": "none"}}))
    alpha, static = "/medial_rectus/alpha", "/medial_rectus/gamma_static"
    assert ours.ours(alpha) and ours.guarded(alpha) and ours.guarded(static)
    assert not ours.ours(static)
    assert not theirs.ours(alpha) and not theirs.guarded(alpha)
    assert theirs.ours("/eye/joint_states") and theirs.guarded("/eye/joint_states")


@pytest.mark.ros
def test_a_toy_kind_runs_offline_and_in_the_stepped_graph(tmp_path, ros_env):
    """The toy, installed as a package outside muscle_ros, runs in `muscle-ros simulate`
    (its CSV columns) and in a stepped graph of one process per node (its own node): the
    bag holds, per muscle, the impulse of the force, equal to the CSV's to the bit."""
    plugin = install_toy(tmp_path / "plugin")
    ros_env["PYTHONPATH"] = f"{plugin}:{ros_env.get('PYTHONPATH', '')}"
    config = write_config(tmp_path, duration=1.0)
    assert load(config).run["layout"] == "processes"
    out = tmp_path / "offline.csv"
    result = cli(["simulate", config, "--out", out], ros_env)
    assert result.returncode == 0, result.stdout
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    bag = tmp_path / "bag"
    result = cli(["up", config, "--record", bag], ros_env)
    assert result.returncode == 0, result.stdout
    recorded = read_bag(bag)
    for m in MUSCLES:
        column = [float(r[f"{m}_impulse"]) for r in rows]
        force = np.array([float(r[f"{m}_F"]) for r in rows])
        assert column[0] == 0.0 and column[-1] == pytest.approx(np.sum(force[:-1]) * DT)
        got = [msg.data for _, msg in recorded[f"/{m}/impulse"]]
        assert got == column, m


@pytest.fixture
def counted(monkeypatch):
    """Every kind record's builder counting its calls: kind name → constructions."""
    made = {}
    for name, record in list(registry._REGISTRY.items()):
        def build(*args, _build=record.build, _name=name):
            made[_name] = made.get(_name, 0) + 1
            return _build(*args)
        monkeypatch.setitem(registry._REGISTRY, name, dataclasses.replace(record, build=build))
    return made


def test_the_wiring_answers_without_a_block(tmp_path):
    """Topology.from_wiring (the bring-up's graph.json) gives what Topology gives: ports,
    readers, counts, what is ours, progress; the values at tick 0 to the bit and type."""
    config = load(write_config(tmp_path, run={"tick_ratio": {"eye": 2}}))
    built = Topology(config)
    read = Topology.from_wiring(config, json.loads(json.dumps(built.wiring())))
    assert all(n.block is None for n in read.nodes)
    assert [(n.name, n.kind, n.muscle, n.process, n.tick_ratio) for n in read.nodes] == \
        [(n.name, n.kind, n.muscle, n.process, n.tick_ratio) for n in built.nodes]
    for ours, theirs in zip(built.nodes, read.nodes):
        assert theirs.inputs == ours.inputs and theirs.outputs == {
            key: Port(p.topic, p.kind) for key, p in ours.outputs.items()}
        initial = ours.initial_outputs()
        assert [(type(v), v) for v in theirs.initial_outputs().values()] == \
            [(type(initial[k]), initial[k]) for k in theirs.outputs]
    for question in ("types", "controller_topics", "progress_topics"):
        assert getattr(read, question)() == getattr(built, question)()
    for recorder in (False, True):
        assert read.subscriber_counts(recorder) == built.subscriber_counts(recorder)
    assert read.multirate and {t: read.every(t) for t in read.types()} == \
        {t: built.every(t) for t in built.types()}
    assert [t for t in read.types() if read.guarded(t)] == \
        [t for t in built.types() if built.guarded(t)]


def test_a_conducted_node_given_the_wiring_builds_its_block_only(tmp_path, counted):
    """Issue 16: a node process of the bring-up (``wiring:=`` its graph.json) builds one
    block, its own, at its tick ratio; without the wiring it builds the whole topology.
    A malformed first JointState holds its publisher's tick-0 value read from the wiring."""
    import rclpy
    from sensor_msgs.msg import JointState
    from muscle_ros.graph.blocks import JOINT
    from muscle_ros.nodes.block_node import BlockNode
    from muscle_ros.nodes.conductor import Conductor
    path = write_config(tmp_path, run={"rate_hz": 200.0, "tick_ratio": {"medial_rectus": 5}},
                        delays={"efferent_ms": 10.0})     # 2 graph ticks, 0 of its own
    config = load(path)
    topology = Topology(config)
    wiring = tmp_path / "graph.json"
    wiring.write_text(json.dumps(topology.wiring()))
    counted.clear()
    base = ["test", "--ros-args", "-p", f"config:={path}", "-p", "conducted:=true"]
    rclpy.init(args=[*base, "-p", f"wiring:={wiring}"])
    try:
        for kind, muscle in (("eye", None), ("muscle", "medial_rectus"),
                             ("spindle", "medial_rectus"), ("cns", None)):
            counted.clear()
            node = BlockNode(kind, muscle=muscle)
            assert counted == {kind: 1}
            assert node.topology.subscriber_counts(False) == topology.subscriber_counts(False)
            if kind == "muscle":
                assert (node.every, node.block.efferent_ticks) == (5, 0)
            if kind == "eye":
                node._on_input("medial_rectus", JOINT, JointState())      # no fields
                spec = topology.node("medial_rectus")
                assert list(node._inbox["medial_rectus"]) == [spec.initial_outputs()["state"]]
            node.destroy_node()
        counted.clear()
        conductor = Conductor()                   # its process: the target's block only
        assert counted == {"target": 1}
        conductor.target.destroy_node()
        conductor.destroy_node()
    finally:
        rclpy.try_shutdown()
    rclpy.init(args=base)                         # by hand: the topology built as before
    try:
        counted.clear()
        BlockNode("eye").destroy_node()
        assert set(counted) == {n.kind for n in topology.nodes}
    finally:
        rclpy.try_shutdown()
