"""`conductor` executable: the saccade target, the start signal and, in stepped mode, /clock.

It waits until the graph is discovered — every output topic has its publisher and all of
its subscribers (consumers, the conductor, the recorder when ``expect_recorder``), or
gives up after ``run.discovery_timeout_s`` naming the unmatched topics — then:

* **stepped**: publishes tick 0 on /clock and releases tick k + 1 as soon as it has
  received the tick-k message of every output topic (a barrier: one hop per tick);
  after ``run.duration_s`` of sim time it prints a JSON summary and exits 0;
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

from ..graph.build import all_blocks, subscriber_counts, target_block
from .block_node import CLOCK_TOPIC, STEPPED_QOS, BlockNode, message_type, qos_for, sim_stamp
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
        blocks = all_blocks(config)
        self.topics = {p.topic: p.kind for b in blocks for p in b.outputs.values()}
        self.expected_subscribers = subscriber_counts(config, expect_recorder)
        self.clock_subscribers = len(blocks) + int(expect_recorder)
        self.counts = dict.fromkeys(self.topics, 0)
        self.complete = 0                       # topics that delivered the current tick
        self.tick = -1
        self.finished = False
        self.clock = self.create_publisher(Clock, CLOCK_TOPIC, STEPPED_QOS)
        for topic, kind in self.topics.items():
            self.create_subscription(message_type(kind), topic,
                                     lambda _msg, topic=topic: self._on_output(topic),
                                     qos_for(self.mode), raw=True)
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
                               f"{self.config.run['discovery_timeout_s']} s: {', '.join(missing)}")
        if missing:
            return
        self.discovery.cancel()
        self.started_at = time.monotonic()
        self.get_logger().info(f"graph matched: {len(self.topics)} topics; {self.mode} run "
                               f"of {self.config.run['duration_s']} s")
        self._release(0)
        if self.mode == "realtime":
            self.create_timer(0.01, self._watch_wall_clock)

    def _release(self, tick: int):
        self.tick, self.complete = tick, 0
        self.clock.publish(Clock(clock=sim_stamp(tick, self.dt)))

    def _on_output(self, topic: str):
        self.counts[topic] += 1
        if self.mode != "stepped" or self.counts[topic] != self.tick + 1:
            return
        self.complete += 1
        if self.complete == len(self.topics):
            if self.tick == self.steps:
                self._finish()
            else:
                self._release(self.tick + 1)

    def _watch_wall_clock(self):
        if time.monotonic() - self.started_at >= self.config.run["duration_s"]:
            self._finish()

    def _finish(self):
        self.finished = True
        wall = time.monotonic() - self.started_at
        print(json.dumps({"mode": self.mode, "ticks": self.tick + 1, "wall_s": wall,
                          "counts": self.counts}), flush=True)


def main(argv=None):
    def make():
        conductor = Conductor()
        return [conductor, conductor.target]
    raise SystemExit(spin(make, argv))


if __name__ == "__main__":
    main()
