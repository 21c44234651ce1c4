"""Issue 18: the plain-rclpy rate-code controller of examples/ in a stepped graph of the
human preset (``--controller none``, the example started beside): the bag equals the
offline run of the same law, tick for tick."""
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml

from graphtools import EYE, REPO, Bringup, run_env
from muscle_ros.bag import read_bag
from test_motoneurons import EXAMPLE, coded_run

pytestmark = pytest.mark.ros


@pytest.fixture
def env(ros_env, tmp_path):
    return run_env(ros_env, tmp_path)


def test_the_example_drives_the_human_preset_in_a_stepped_graph(tmp_path, spawn, env):
    data = yaml.safe_load((REPO / "config/oculomotor_human.yaml").read_text())
    data["run"].update(controller="none", duration_s=0.3, discovery_timeout_s=60.0)
    config = tmp_path / "human.yaml"
    config.write_text(yaml.safe_dump(data, sort_keys=False))
    controller = spawn([sys.executable, str(EXAMPLE), "--ros-args", "-p", "rate_hz:=1000.0",
                        "-p", "targets_deg:=[0.0, 0.0, 0.05, 10.0]"],
                       env=env, stderr=subprocess.PIPE, text=True)
    bag = tmp_path / "bag"
    up = Bringup(spawn, env, config, "--record", bag)
    assert up.wait() == 0, up.output
    spawn.stop(controller)
    theta = [m.position[0] for _, m in read_bag(bag)[EYE]]
    expected, _, _ = coded_run([(0.0, 0.0), (0.05, 10.0)], 0.0, 0.3)
    assert len(theta) > 250
    assert np.array_equal(np.degrees(theta), expected[:len(theta)])
    assert math.degrees(theta[-1]) > 8.0                    # the coded 10° saccade
