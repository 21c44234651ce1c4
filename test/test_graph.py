"""Integration tests of the node graph: real processes, real DDS (Fast DDS on loopback).

Short runs of the paper's oculomotor config: 200 Hz, a single saccade 0 → 0.05 rad.
"""
from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from conftest import make_ros_env
from muscle_ros.bag import message_counts, read_bag
from muscle_ros.graph.blocks import TARGET_TOPIC, eye_topic, muscle_topics

REPO = Path(__file__).resolve().parents[1]
MUSCLES = ("medial_rectus", "lateral_rectus")
SACCADE_TOLERANCE_RAD = 0.005     # |θ − θ*| at the end of the fixation (README)
REALTIME_TOLERANCE_RAD = 0.005    # |θ_realtime − θ_offline| over the run (README)

pytestmark = pytest.mark.ros


def write_config(tmp_path, duration=8.0, **run) -> Path:
    data = yaml.safe_load((REPO / "config/oculomotor.yaml").read_text())
    data["run"].update(duration_s=duration, **run)
    data["cns"]["targets"] = [[0.0, 0.0], [0.5, 0.05]]
    path = tmp_path / "saccade.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def muscle_ros(args, env, timeout=120) -> subprocess.CompletedProcess:
    """Run the CLI in its own process group; on a timeout kill the whole group."""
    proc = subprocess.Popen([sys.executable, "-m", "muscle_ros.cli", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"muscle-ros {' '.join(map(str, args))} timed out:\n{out}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out)


def offline(config, env, tmp_path) -> dict:
    out = tmp_path / "offline.csv"
    result = muscle_ros(["simulate", config, "--out", out], env)
    assert result.returncode == 0, result.stdout
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def bag_series(bag) -> dict:
    msgs = read_bag(bag)
    series = {"theta": np.array([m.position[0] for _, m in msgs[eye_topic()]]),
              "target": np.array([m.data for _, m in msgs[TARGET_TOPIC]])}
    for name in MUSCLES:
        t = muscle_topics(name)
        series[f"{name}_alpha"] = np.array([m.data for _, m in msgs[t["alpha"]]])
        series[f"{name}_F"] = np.array([m.effort[0] for _, m in msgs[t["state"]]])
        series[f"{name}_ii"] = np.array([m.data for _, m in msgs[t["ii"]]])
    return series


@pytest.fixture(scope="module")
def stepped_bags(tmp_path_factory, ros_test_environment):
    """Two stepped runs of the same config (process layout) and the offline CSV."""
    ros_env = make_ros_env()
    tmp = tmp_path_factory.mktemp("stepped")
    config = write_config(tmp)
    bags = []
    for i in range(2):
        bag = tmp / f"bag{i}"
        result = muscle_ros(["up", config, "--mode", "stepped", "--record", bag], ros_env)
        assert result.returncode == 0, result.stdout
        bags.append(bag)
    return config, bags, offline(config, ros_env, tmp)


def test_graph_performs_the_saccade(stepped_bags):
    _, (bag, _), _ = stepped_bags
    s = bag_series(bag)
    assert abs(s["theta"][-1] - 0.05) < SACCADE_TOLERANCE_RAD
    assert s["theta"].max() < 0.05 + SACCADE_TOLERANCE_RAD        # no overshoot beyond it
    assert np.isfinite(s["theta"]).all()


def test_bag_has_every_topic_and_opens_with_mcap(stepped_bags):
    _, (bag, _), _ = stepped_bags
    expected = {eye_topic(), TARGET_TOPIC, "/clock"}
    for name in MUSCLES:
        expected |= set(muscle_topics(name).values())
    counts = message_counts(bag)
    assert set(counts) == expected
    ticks = counts[eye_topic()]
    assert ticks == 8.0 * 200 + 1
    assert all(n == ticks for t, n in counts.items() if t != "/clock"), counts  # nothing lost
    clock = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in read_bag(bag, ["/clock"])["/clock"]]
    assert clock[0] >= 0 and np.all(np.diff(clock) > 0) and clock[-1] == 8.0   # released sim time
    seen = {}
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as fh:
            for _, channel, _ in make_reader(fh).iter_messages():
                seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert seen == counts


def test_stepped_runs_are_identical(stepped_bags):
    _, (a, b), _ = stepped_bags
    ra, rb = read_bag(a), read_bag(b)
    assert {t: len(v) for t, v in ra.items()} == {t: len(v) for t, v in rb.items()}
    for topic in ra:
        if topic == "/clock":
            continue
        for (_, ma), (_, mb) in zip(ra[topic], rb[topic]):
            if hasattr(ma, "data"):
                assert ma.data == mb.data
            else:
                assert (list(ma.position), list(ma.velocity), list(ma.effort), ma.header.stamp) \
                    == (list(mb.position), list(mb.velocity), list(mb.effort), mb.header.stamp)


def test_stepped_run_equals_offline_simulation(stepped_bags):
    _, (bag, _), sim = stepped_bags
    s = bag_series(bag)
    assert len(s["theta"]) == len(sim["theta"])
    np.testing.assert_allclose(s["theta"], sim["theta"], rtol=0, atol=1e-9)
    for name in MUSCLES:
        for key in ("alpha", "F", "ii"):
            np.testing.assert_allclose(s[f"{name}_{key}"], sim[f"{name}_{key}"], rtol=0, atol=1e-9)
    assert np.array_equal(s["theta"], sim["theta"])                 # in fact to the bit


def test_single_process_layout_equals_offline(tmp_path, ros_env):
    config = write_config(tmp_path, duration=4.0, layout="single")
    bag = tmp_path / "bag"
    result = muscle_ros(["up", config, "--record", bag], ros_env)
    assert result.returncode == 0, result.stdout
    sim = offline(config, ros_env, tmp_path)
    assert np.array_equal(bag_series(bag)["theta"], sim["theta"])


def test_realtime_run_stays_near_offline(tmp_path, ros_env):
    config = write_config(tmp_path, duration=6.0)
    bag = tmp_path / "bag"
    result = muscle_ros(["up", config, "--mode", "realtime", "--record", bag], ros_env)
    assert result.returncode == 0, result.stdout
    rt = bag_series(bag)["theta"]
    sim = offline(config, ros_env, tmp_path)["theta"]
    assert rt[0] == sim[0] == 0.0                  # the recorder heard the run from its start
    # realtime ticks are not phase-locked: compare on the shorter of the two time bases
    n = min(len(rt), len(sim))
    assert n > 0.9 * len(sim)
    assert np.abs(rt[:n] - sim[:n]).max() < REALTIME_TOLERANCE_RAD


def test_custom_controller_drives_the_eye(tmp_path, ros_env):
    wrapper = tmp_path / "my_controller"
    wrapper.write_text(f"#!{sys.executable}\nimport sys\n"
                       f"sys.path.insert(0, {str(REPO / 'examples/my_controller')!r})\n"
                       "from my_controller.controller import main\nmain()\n")
    wrapper.chmod(0o755)
    config = write_config(tmp_path, duration=8.0)
    bag = tmp_path / "bag"
    result = muscle_ros(["up", config, "--controller", wrapper, "--record", bag], ros_env)
    assert result.returncode == 0, result.stdout
    s = bag_series(bag)
    assert 0.015 < s["theta"][-1] < 0.05 + SACCADE_TOLERANCE_RAD   # P control: towards θ*
    default = offline(config, ros_env, tmp_path)
    assert not np.array_equal(s["medial_rectus_alpha"], default["medial_rectus_alpha"])


def test_bad_config_is_one_clear_error(tmp_path, ros_env):
    bad = tmp_path / "bad.yaml"
    bad.write_text("run:\n  rate_hz: fast\n")
    result = muscle_ros(["up", bad], ros_env, timeout=30)
    assert result.returncode == 2
    assert result.stdout.strip() == f"error: {bad}: run.rate_hz: expected float, got 'fast'"
