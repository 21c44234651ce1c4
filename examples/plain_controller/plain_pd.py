#!/usr/bin/env python3
"""A controller for muscle_ros's graph in plain rclpy: it imports nothing of muscle_ros.

A PD law on the eye's angle: α = clip(REST + direction · (kp·(θ* − θ) − kd·ω), 0, ALPHA_MAX)
to every muscle, from ``eye/joint_states`` and ``cns/target``. It keeps the contract of
docs/controller.md in both timing modes:

* **stepped** — it counts the ticks /clock releases (transient local, keep-last 1) and
  publishes one α per muscle for each released tick: tick 0 at rest, tick k once the
  messages of tick k − 1 have arrived on both inputs (one FIFO per input); reliable,
  keep-all, both ways. Once its readers have matched a publisher each it says
  ``graph/ready`` (so the conductor starts at once instead of after its 5 s grace).
* **realtime** — a wall-clock timer at run.rate_hz publishes α on the latest inputs
  (rest until both arrived); reliable, keep-last 10.

Run it in the slot (the bring-up starts it with ``-r __node:=cns -p config:=<the YAML>``;
its ``#!`` runs the ``python3`` on PATH, which must import rclpy: the venv's, with
``.venv/bin`` first on PATH, or a sourced ROS 2):

    muscle-ros up config/oculomotor.yaml --controller examples/plain_controller/plain_pd.py

or start it yourself beside the bring-up, under any name:

    muscle-ros up config/oculomotor.yaml --controller none
    python3 examples/plain_controller/plain_pd.py --ros-args -r __node:=my_pd \\
        -p config:=config/oculomotor.yaml

Parameters: ``config`` (the graph's YAML: run.mode, run.rate_hz and the muscles' names and
directions are read from it), ``kp`` [pps/rad], ``kd`` [pps·s/rad].
"""
from __future__ import annotations

import json
import math
import signal
from collections import deque

import rclpy
import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

REST = 60.0           # pps to every muscle at zero command
ALPHA_MAX = 90.0      # pps: the shipped muscles pull less above ≈ 92 pps
KP, KD = 4000.0, 50.0
DEFAULT_MUSCLES = [{"name": "medial_rectus", "direction": 1},
                   {"name": "lateral_rectus", "direction": -1}]

STEPPED = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
REALTIME = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE)
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
READY = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL)


def alpha(theta: float, omega: float, target: float, direction: int,
          kp: float = KP, kd: float = KD) -> float:
    """The PD law for one muscle [pps]."""
    u = kp * (target - theta) - kd * omega
    return min(max(REST + direction * u, 0.0), ALPHA_MAX)


def read_config(path: str) -> tuple[str, float, list]:
    """(run.mode, run.rate_hz, muscles) of the graph's YAML, with the schema's defaults."""
    data = {}
    if path:
        with open(path) as fh:
            data = yaml.safe_load(fh) or {}
    run = data.get("run") or {}
    return (run.get("mode", "stepped"), float(run.get("rate_hz", 1000.0)),
            data.get("muscles") or DEFAULT_MUSCLES)


class PlainPD(Node):
    def __init__(self):
        super().__init__("plain_pd")
        config = self.declare_parameter("config", "").value
        self.kp = self.declare_parameter("kp", KP).value
        self.kd = self.declare_parameter("kd", KD).value
        self.mode, self.rate_hz, muscles = read_config(config)
        self.dt = 1.0 / self.rate_hz
        self.directions = {m["name"]: int(m["direction"]) for m in muscles}
        qos = STEPPED if self.mode == "stepped" else REALTIME
        # relative names: under the bring-up's namespace (-r __ns:=…) they follow it
        self.alpha = {m: self.create_publisher(Float64, f"{m}/alpha", qos)
                      for m in self.directions}
        self.inbox = {"eye": deque(), "target": deque()}     # stepped: one FIFO per input
        self.latest = {}                                     # realtime: the last of each
        self.subs = [
            self.create_subscription(JointState, "eye/joint_states",
                                     lambda m: self.on_input("eye", (m.position[0],
                                                                     m.velocity[0])), qos),
            self.create_subscription(Float64, "cns/target",
                                     lambda m: self.on_input("target", m.data), qos)]
        self.ready = self.create_publisher(String, "graph/ready", READY)
        self.tick, self.released = 0, -1
        if self.mode == "stepped":
            self.create_subscription(Clock, "/clock", self.on_clock, CLOCK)
            self.ready_timer = self.create_timer(0.05, self.say_ready_when_matched)
        else:
            self.create_timer(self.dt, self.on_timer)

    def say_ready_when_matched(self):
        """graph/ready once every reader of ours has matched a publisher: what the graph
        publishes from tick 0 on then reaches us (a volatile reader drops what came before)."""
        if all(sub.get_publisher_count() > 0 for sub in self.subs):
            self.ready.publish(String(data=json.dumps(
                {"node": self.get_name(), "mode": self.mode, "rate_hz": self.rate_hz,
                 "conducted": True})))
            self.ready_timer.cancel()

    def on_input(self, key, value):
        if self.mode == "stepped":
            self.inbox[key].append(value)
            self.advance()
        else:
            self.latest[key] = value

    def on_clock(self, msg):
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.released = round(ns / (self.dt * 1e9))          # the last tick released
        self.advance()

    def advance(self):
        """Publish every released tick whose inputs (those of the tick before) are in."""
        while self.tick <= self.released and (self.tick == 0 or all(self.inbox.values())):
            if self.tick == 0:
                self.publish(0.0, 0.0, 0.0, rest=True)
            else:
                (theta, omega), target = self.inbox["eye"].popleft(), self.inbox["target"].popleft()
                self.publish(theta, omega, target)
            self.tick += 1

    def on_timer(self):
        if len(self.latest) == 2:
            (theta, omega), target = self.latest["eye"], self.latest["target"]
            self.publish(theta, omega, target)
        else:
            self.publish(0.0, 0.0, 0.0, rest=True)

    def publish(self, theta, omega, target, rest=False):
        for m, direction in self.directions.items():
            value = REST if rest else alpha(theta, omega, target, direction, self.kp, self.kd)
            self.alpha[m].publish(Float64(data=value))


def main():
    # SIGINT and SIGTERM (what the bring-up sends) end the spin and shut down cleanly: the
    # publishers leave the graph at once, and the conductor names this node as gone
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    node = PlainPD()
    try:
        while rclpy.ok() and not stop:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
