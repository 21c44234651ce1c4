"""Multi-rate nodes (``run.tick_ratio``, docs/running.md § Multi-rate): a node of ratio n
steps by n·dt and publishes at the ticks k ≡ 0 (mod n) only, its readers hold its last
message; offline and the stepped graph alike, to the bit. Bad ratios: one line, exit 2."""
from __future__ import annotations

import pytest
import yaml

from graphtools import MUSCLES, cli, write_config
from muscle_ros.bag import custom_data, read_bag
from muscle_ros.cli import main
from muscle_ros.graph.schema import ConfigError, load, validate
from muscle_ros.graph.simulate import run_config
from muscle_ros.graph.topology import Topology

SMALL_STEP = [[0.0, 0.0], [0.05, 0.002]]
"""A step the paper's PI controller follows unclipped: its α move at every one of its ticks."""


def multirate_config(tmp_path, duration=0.5, **ratio):
    """The paper preset at 200 Hz (graphtools.write_config), the small step, the ratios."""
    path = write_config(tmp_path, duration=duration, run={"tick_ratio": ratio})
    data = yaml.safe_load(path.read_text())
    data["cns"]["targets"] = SMALL_STEP
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def changes(values) -> list:
    return [k for k in range(1, len(values)) if values[k] != values[k - 1]]


def test_a_controller_at_half_the_rate_holds_its_commands(tmp_path):
    """cns at ratio 2: its α change at even ticks only, and often (it steps there, by 2 dt);
    the eye moves as with the controller at every tick, within 3 % of its travel (0.5 s);
    ratio 1 given explicitly is the default to the bit."""
    trace = run_config(load(multirate_config(tmp_path, cns=2)))
    alpha = trace["medial_rectus/alpha"]
    assert len(changes(alpha)) > 30 and all(k % 2 == 0 for k in changes(alpha))
    default = run_config(load(multirate_config(tmp_path / "one", cns=1)))
    plain = run_config(load(multirate_config(tmp_path / "plain")))
    assert default == plain and default["medial_rectus/alpha"] != alpha
    theta = [s.position for s in trace["eye/joint_states"]]
    travel = [s.position for s in default["eye/joint_states"]]
    assert max(abs(a - b) for a, b in zip(theta, travel)) < 0.03 * travel[-1]


@pytest.mark.parametrize("ratio, says", [
    ({"cns": 2.5}, "run.tick_ratio.cns: 2.5 is not a whole number >= 1 of ticks"),
    ({"cns": 0}, "run.tick_ratio.cns: 0 is not a whole number >= 1 of ticks"),
    ({"eye": "2"}, "run.tick_ratio.eye: '2' is not a whole number >= 1 of ticks"),
    ({"brain": 2}, "run.tick_ratio.brain: unknown node 'brain' (the graph's nodes: target, cns,"),
])
def test_a_bad_tick_ratio_is_one_line_and_exit_2(tmp_path, capsys, ratio, says):
    config = multirate_config(tmp_path, **ratio)
    with pytest.raises(SystemExit) as end:
        main(["simulate", str(config), "--out", str(tmp_path / "x.csv")])
    out, err = capsys.readouterr()
    assert end.value.code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"error: {config}") and says in err, err
    assert not (tmp_path / "x.csv").exists()


def test_a_whole_float_ratio_is_taken_and_a_user_controller_may_have_one():
    assert validate({"run": {"tick_ratio": {"cns": 3.0}}}).run["tick_ratio"] == {"cns": 3}
    topology = Topology(validate({"run": {"controller": "none", "tick_ratio": {"cns": 2}}}))
    assert topology.every("/medial_rectus/alpha") == 2 and topology.every("/eye/joint_states") == 1
    with pytest.raises(ConfigError, match="run.tick_ratio: node name 3 is not an identifier"):
        validate({"run": {"tick_ratio": {3: 2}}})


@pytest.mark.ros
def test_stepped_graph_with_a_controller_at_half_the_rate_equals_offline(tmp_path, ros_env):
    """One process per node, cns at ratio 2, 0.5 s: cns publishes 51 messages per output
    for 101 ticks, equal to the offline trace at its ticks; every other topic and θ equal
    the offline trace at every tick, to the bit; plot places α on the even ticks."""
    from muscle_ros.tools.plot import load_series
    config = multirate_config(tmp_path, cns=2)
    bag = tmp_path / "bag"
    result = cli(["up", config, "--record", bag], ros_env)
    assert result.returncode == 0, result.stdout
    trace = run_config(load(config))
    recorded = read_bag(bag)
    for m in MUSCLES:
        alpha = [msg.data for _, msg in recorded[f"/{m}/alpha"]]
        assert len(alpha) == 51 and alpha == trace[f"{m}/alpha"][::2], m
        ii = [msg.data for _, msg in recorded[f"/{m}/spindle_ii"]]
        assert ii == trace[f"{m}/spindle_ii"], m
    theta = [msg.position[0] for _, msg in recorded["/eye/joint_states"]]
    assert theta == [s.position for s in trace["eye/joint_states"]]
    assert '"/medial_rectus/alpha": 2' in custom_data(bag)["muscle_ros.tick_ratio"]
    t, values = load_series(bag)["medial_rectus_alpha"]
    assert t[1] == pytest.approx(0.01) and list(values) == trace["medial_rectus/alpha"][::2]


def test_a_delay_off_a_slow_nodes_ticks_is_said():
    """A node of ratio n counts its delays in its own ticks (built at rate/n): 10 ms at
    200 Hz is 2 graph ticks, but 0.4 of a muscle's at ratio 5, which runs it as 0."""
    from muscle_ros.graph.build import config_notes
    config = validate({"run": {"rate_hz": 200.0, "tick_ratio": {"medial_rectus": 5}},
                       "delays": {"efferent_ms": 10.0}})
    assert config_notes(config) == [
        "delays.efferent_ms: 10 ms runs as 0 ticks = 0 ms where node medial_rectus counts it "
        "(run.tick_ratio.medial_rectus 5: 25 ms ticks)"]
    muscle = Topology(config).node("medial_rectus").block
    assert muscle.efferent_ticks == 0
