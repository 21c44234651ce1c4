"""BlockNode: the thin rclpy adapter that runs one block of :mod:`muscle_ros.graph`.

Both modes: the node subscribes to /clock only once every publisher has matched all the
subscriptions the graph has for its topic (a sample written before a reader matched would
be lost to it), and the conductor starts only when every /clock subscriber is there.

* **stepped** — /clock carries the sim time released so far; tick k is due once it has
  reached k·dt, and runs once the messages of tick k − 1 have arrived on every input (one
  FIFO per input: each topic carries exactly one message per tick, reliable and in
  order). Outputs are stamped with sim time k·dt. However far the conductor releases
  ahead, every tick reads the same inputs, so the run equals the offline simulator's to
  the bit.
* **realtime** — the first /clock message (the conductor's start signal) starts a
  wall-clock timer at the configured rate that steps the block on the latest value of
  every input (zero-order hold); before every input has arrived it republishes its
  initial outputs. Stamps are wall time.

QoS: reliable; keep-all in stepped mode (nothing may be lost), keep-last 10 in realtime
mode (a late message is superseded; drops are counted by the recorder's totals).
"""
from __future__ import annotations

import math
import time
from collections import deque

from builtin_interfaces.msg import Time
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ..graph.blocks import JOINT, JointSample
from ..graph.build import subscriber_counts

STEPPED_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
REALTIME_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.RELIABLE)
CLOCK_TOPIC = "/clock"

# No QoS-event handlers (rclpy adds two per publisher and subscription by default, to log
# an incompatible QoS or type): each is one more entity in every wait of the executor,
# ≈ 25 % of a stepped tick. A mismatch leaves its topic unmatched, and the conductor names
# the unmatched topics after run.discovery_timeout_s.
QUIET_PUBLISHER = {"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)}
QUIET_SUBSCRIPTION = {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)}


def qos_for(mode: str) -> QoSProfile:
    return STEPPED_QOS if mode == "stepped" else REALTIME_QOS


def message_type(kind: str):
    return JointState if kind == JOINT else Float64


def joint_name(topic: str) -> str:
    """JointState joint name of a port: the topic's namespace (``/eye/...`` → ``eye``)."""
    return topic.strip("/").split("/")[0]


def to_message(kind: str, value, topic: str, stamp):
    if kind != JOINT:
        return Float64(data=value)
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = [joint_name(topic)]
    msg.position, msg.velocity, msg.effort = [value.position], [value.velocity], [value.effort]
    return msg


def from_message(kind: str, msg):
    """Float64 → float; JointState → JointSample (None if a field is missing or not finite)."""
    if kind != JOINT:
        return msg.data
    if not (msg.position and msg.velocity and msg.effort):
        return None
    sample = JointSample(msg.position[0], msg.velocity[0], msg.effort[0])
    return sample if all(map(math.isfinite, sample)) else None


def sim_stamp(tick: int, dt: float) -> Time:
    ns = round(tick * dt * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_tick(stamp: Time, dt: float) -> int:
    """The tick of a sim-time stamp (the inverse of :func:`sim_stamp`)."""
    return round((stamp.sec * 1_000_000_000 + stamp.nanosec) / (dt * 1e9))


class BlockNode(Node):
    """Ports of a block as topics; steps as described in the module doc.

    Two-phase: construct (a plain node, so that subclasses can declare parameters), then
    :meth:`attach` the block built from them.
    """

    def attach(self, block, config) -> "BlockNode":
        """Wire ``block`` with the timing of ``config`` (a validated Config)."""
        mode, dt = config.run["mode"], config.dt
        self.block, self.mode, self.dt = block, mode, dt
        if not self.has_parameter("expect_recorder"):
            self.declare_parameter("expect_recorder", False)
        expected = subscriber_counts(config, self.get_parameter("expect_recorder").value)
        self.state = block.initial_state()
        self.tick = 0
        self.malformed = 0
        qos = qos_for(mode)
        self._pubs = {key: (port, self.create_publisher(message_type(port.kind), port.topic, qos,
                                                        **QUIET_PUBLISHER))
                      for key, port in block.outputs.items()}
        self._unmatched = [(pub, expected.get(port.topic, 0)) for port, pub in self._pubs.values()]
        self._inbox = {key: deque() for key in block.inputs}
        self._latest = {}
        for key, port in block.inputs.items():
            self.create_subscription(message_type(port.kind), port.topic,
                                     lambda msg, key=key, kind=port.kind: self._on_input(key, kind, msg),
                                     qos, **QUIET_SUBSCRIPTION)
        self._released = -1                              # the last tick /clock released
        self._match_timer = self.create_timer(0.01, self._subscribe_clock_when_matched)
        return self

    def _subscribe_clock_when_matched(self):
        """Subscribe to /clock once every publisher has matched all the subscriptions its
        topic has in the graph: the conductor starts the run only when it sees every
        /clock subscriber, so no sample of tick 0 is written before its readers exist."""
        self._unmatched = [(pub, n) for pub, n in self._unmatched if pub.get_subscription_count() < n]
        if self._unmatched:
            return
        self.destroy_timer(self._match_timer)
        self._clock_sub = self.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, STEPPED_QOS,
                                                   **QUIET_SUBSCRIPTION)

    def _on_input(self, key, kind, msg):
        value = from_message(kind, msg)
        if value is None:                                # malformed JointState: counted
            self.malformed += 1
            self._warn_malformed(key)
            if self.mode == "stepped":                   # keep the tick count: hold the last
                value = self._inbox[key][-1] if self._inbox[key] else self._latest.get(key)
            if value is None:
                return
        self._latest[key] = value
        if self.mode == "stepped":
            self._inbox[key].append(value)
            self._advance()

    def _on_clock(self, msg):
        if self.mode == "realtime":                      # start signal: run on the wall clock
            self.destroy_subscription(self._clock_sub)
            self.create_timer(self.dt, self._on_timer)
            return
        self._released = stamp_tick(msg.clock, self.dt)
        self._advance()

    def _advance(self):
        while self.tick <= self._released and (self.tick == 0 or all(self._inbox.values())):
            if self.tick == 0:
                outputs = self.block.initial_outputs(self.state)
            else:
                inputs = {key: queue.popleft() for key, queue in self._inbox.items()}
                self.state, outputs = self.block.step(self.state, inputs, self.dt)
            self._publish(outputs, sim_stamp(self.tick, self.dt))
            self.tick += 1

    def _on_timer(self):
        if self.tick and len(self._latest) == len(self._inbox):
            self.state, outputs = self.block.step(self.state, dict(self._latest), self.dt)
        else:
            outputs = self.block.initial_outputs(self.state)
        self._publish(outputs, self.get_clock().now().to_msg())
        self.tick += 1

    def _publish(self, outputs, stamp):
        self._last_publish = time.monotonic()
        if self._first_publish is None:
            self._first_publish = self._last_publish
        self._check_counters()
        for key, (port, pub) in self._pubs.items():
            pub.publish(to_message(port.kind, outputs[key], port.topic, stamp))

    # --- Fault reporting (docs/reliability.md) -------------------------------------------
    # A rate-limited warning when the block's bad-input Counters grow (checked before every
    # publish: one identity test, Counters only change by _replace); the exit report is
    # printed by nodes.common.spin once the readers acknowledged what was published.
    _reported_counters = None
    _first_publish = _last_publish = None          # time.monotonic() of the ticks' publish

    def _check_counters(self):
        counters = getattr(self.state, "counters", None)
        if counters is self._reported_counters:
            return
        self._reported_counters = counters
        if counters is not None and any(counters):
            totals = ", ".join(f"{k} {v}" for k, v in counters._asdict().items())
            self.get_logger().warning(f"bad input handled, totals: {totals}",
                                      throttle_duration_sec=1.0)

    def _warn_malformed(self, key):
        self.get_logger().warning(
            f"malformed or non-finite JointState on {self.block.inputs[key].topic} ignored "
            f"(last valid value held); {self.malformed} so far", throttle_duration_sec=1.0)

    def fault_report(self) -> dict:
        """{"node", "counters", "malformed", "published", "rate_hz"}: bad input handled,
        messages sent, ticks per wall second from the first publish to the last."""
        counters = getattr(self.state, "counters", None)
        span = (self._last_publish - self._first_publish) if self.tick > 1 else 0.0
        return {"node": self.get_name(),
                "counters": counters._asdict() if counters is not None else {},
                "malformed": self.malformed,
                "published": {port.topic: self.tick for port in self.block.outputs.values()},
                "rate_hz": (self.tick - 1) / span if span > 0 else None}
