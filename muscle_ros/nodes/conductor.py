"""`conductor` executable: the saccade target, the start signal and, in stepped mode, /clock.

It waits until the graph is discovered — every output topic has its publisher and all of
its subscribers (consumers, the conductor, the recorder when ``expect_recorder``), or
gives up after ``run.discovery_timeout_s`` naming the unmatched topics — then:

* **stepped**: releases sim time on /clock up to ``run.ticks_in_flight`` ticks ahead of
  the slowest node — it hears one output per node, the progress topics of
  :func:`~muscle_ros.graph.build.progress_topics` — in steps of half of that (one /clock
  message releases several ticks). A node steps tick k once /clock has released it and
  its inputs of tick k − 1 have arrived, so the ticks in flight change nothing but the
  speed: with 1 it is a lockstep barrier (clock → node → conductor, two hops and one
  /clock message a tick), with more the loop runs at the pace of its own data.
  After ``run.duration_s`` of sim time it prints a JSON summary and exits 0;
* **realtime**: publishes one /clock message (t = 0) that starts every node's timer,
  and exits after ``run.duration_s`` of wall time.

The saccade target (:class:`~muscle_ros.graph.blocks.TargetBlock`) runs in this process
as a second node.
"""
from __future__ import annotations

import json
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ..graph.build import all_blocks, progress_topics, subscriber_counts, target_block
from .block_node import (CLOCK_TOPIC, QUIET_PUBLISHER, QUIET_SUBSCRIPTION, STEPPED_QOS,
                         BlockNode, message_type, sim_stamp)
from .common import declare_config, spin


class TargetNode(BlockNode):
    def __init__(self, config):
        super().__init__("target")
        self.attach(target_block(config), config)


class Conductor(Node):
    def __init__(self):
        super().__init__("conductor")
        self.config = config = declare_config(self)
        expect_recorder = self.declare_parameter("expect_recorder", False).value
        self.mode, self.dt, self.steps = config.run["mode"], config.dt, config.steps
        self.in_flight = config.run["ticks_in_flight"]
        self.batch = max(1, self.in_flight // 2)        # ticks one /clock message releases
        blocks = all_blocks(config)
        kinds = {p.topic: p.kind for b in blocks for p in b.outputs.values()}
        self.expected_subscribers = subscriber_counts(config, expect_recorder)
        self.clock_subscribers = len(blocks) + int(expect_recorder)
        self.counts = dict.fromkeys(progress_topics(config) if self.mode == "stepped" else (), 0)
        self.tick = -1                          # the last tick released
        self.finished = False
        self.clock = self.create_publisher(Clock, CLOCK_TOPIC, STEPPED_QOS, **QUIET_PUBLISHER)
        for topic in self.counts:
            self.create_subscription(message_type(kinds[topic]), topic,
                                     lambda _msg, topic=topic: self._on_output(topic),
                                     STEPPED_QOS, raw=True, **QUIET_SUBSCRIPTION)
        self.discovery = self.create_timer(0.01, self._wait_for_graph)
        self.discovery_deadline = time.monotonic() + config.run["discovery_timeout_s"]
        self.started_at = None
        self.target = TargetNode(config)

    def unmatched(self) -> list:
        """Topics (or /clock) whose publishers or subscribers are not all discovered yet."""
        missing = [t for t, n in self.expected_subscribers.items()
                   if self.count_publishers(t) < 1 or self.count_subscribers(t) < n]
        if self.clock.get_subscription_count() < self.clock_subscribers:
            missing.append(CLOCK_TOPIC)
        return missing

    def _wait_for_graph(self):
        missing = self.unmatched()
        if missing and time.monotonic() > self.discovery_deadline:
            raise RuntimeError(f"graph not matched after run.discovery_timeout_s = "
                               f"{self.config.run['discovery_timeout_s']} s: {', '.join(missing)} "
                               f"(not started, or started with another type or QoS: "
                               f"README § Topics)")
        if missing:
            return
        self.discovery.cancel()
        self.started_at = time.monotonic()
        self.get_logger().info(f"graph matched: {len(self.expected_subscribers)} topics; {self.mode} run "
                               f"of {self.config.run['duration_s']} s")
        crowded = {t: n for t in [*self.expected_subscribers, CLOCK_TOPIC]
                   if (n := self.count_publishers(t)) > 1}
        if crowded:                             # e.g. a second graph on this ROS_DOMAIN_ID
            self.get_logger().warning(
                f"topics with more than the graph's one publisher: {crowded} — another graph "
                f"on ROS_DOMAIN_ID? (its messages mix in; a stepped run can stall)")
        if self.mode == "stepped":
            self._release_ahead(done=0)
        else:
            self._release(0)
            self.create_timer(0.01, self._watch_wall_clock)

    def _release(self, tick: int):
        self.tick = tick
        self.clock.publish(Clock(clock=sim_stamp(tick, self.dt)))

    def _release_ahead(self, done: int):
        """Release up to ``run.ticks_in_flight`` ticks beyond the ``done`` ones, once
        that is ``batch`` more than released (or the last tick)."""
        last = min(done - 1 + self.in_flight, self.steps)
        if last - self.tick >= self.batch or (last == self.steps and last > self.tick):
            self._release(last)

    def _on_output(self, topic: str):
        self.counts[topic] += 1
        self._on_progress()

    def _on_progress(self):
        done = min(self.counts.values())              # ticks every node has published
        if done == self.steps + 1:
            self._finish()
        else:
            self._release_ahead(done)

    def request_stop(self):
        """Stepped: release nothing more, finish once every node has run the released
        ticks (so every topic of the bag ends on the same tick); realtime: now."""
        if self.mode == "stepped" and self.started_at is not None:
            self.steps = self.tick
            self._on_progress()
        else:
            self._finish()

    def _watch_wall_clock(self):
        if time.monotonic() - self.started_at >= self.config.run["duration_s"]:
            self._finish()

    def _finish(self):
        self.finished = True
        wall = time.monotonic() - (self.started_at or time.monotonic())
        print(json.dumps({"mode": self.mode, "ticks": self.tick + 1, "wall_s": wall}),
              flush=True)


def main(argv=None):
    def make():
        conductor = Conductor()
        return [conductor, conductor.target]
    raise SystemExit(spin(make, argv))


if __name__ == "__main__":
    main()
