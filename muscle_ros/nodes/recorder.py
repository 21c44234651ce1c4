"""Recorder node: writes the CDR bytes of the given topics to a split rosbag2 bag.

Subscriptions take raw (``raw=True``) messages, so the bag holds exactly the bytes
received.  QoS: reliable, keep-all, volatile.  The recorder's readers never discard
a sample; if the recorder falls behind, reliable flow control makes a keep-all
publisher wait (a keep-last publisher may overwrite samples not yet acknowledged).
A best-effort publisher does not match and is not recorded.  Each message is stamped
with its receive wall time (ns, clamped to be non-decreasing).  The bag is split
into closed files every ``split_seconds`` (see `muscle_ros.bag`); a 0.1 s
steady-clock timer does the split while no message arrives, so it works with
``use_sim_time`` too.

`Recorder` holds only the bag logic and runs in any executor; `main` is the
executable, with its own SIGINT/SIGTERM handling::

    recorder --bag DIR --topic /a:std_msgs/msg/Float64 --topic /b:sensor_msgs/msg/JointState
             [--split-seconds 0.5] [--ros-args ...]

On SIGINT or SIGTERM it stops spinning, takes the messages already delivered,
closes the bag and prints ``{"bag": DIR, "counts": {topic: n}}`` on one line.
"""

from __future__ import annotations

import argparse
import importlib
import json
import signal
import sys
import threading
import time
from functools import partial

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from muscle_ros.bag import BagWriter
from muscle_ros.nodes.block_node import QUIET_SUBSCRIPTION

QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
SPLIT_CHECK_SECONDS = 0.1


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``."""
    pkg, kind, name = msgtype.split('/')
    if kind != 'msg':
        raise ValueError(f'not a message type: {msgtype!r}')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


class Recorder(Node):
    """Record `topics` (``{name: 'pkg/msg/Type'}``) into the new bag `bag_dir`."""

    def __init__(self, bag_dir: str, topics: dict[str, str], split_seconds: float = 0.5,
                 node_name: str = 'recorder'):
        super().__init__(node_name)
        classes = {name: message_class(msgtype) for name, msgtype in topics.items()}
        self._writer = BagWriter(bag_dir, topics, split_seconds)
        for name, cls in classes.items():
            self.create_subscription(cls, name, partial(self._on_message, name), QOS, raw=True,
                                     **QUIET_SUBSCRIPTION)
        self.create_timer(min(SPLIT_CHECK_SECONDS, split_seconds), self._writer.split_if_due,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def bag_dir(self) -> str:
        """The bag directory."""
        return str(self._writer.path)

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded per topic."""
        return dict(self._writer.counts)

    def _on_message(self, topic: str, data: bytes) -> None:
        self._writer.write(topic, data, time.time_ns())

    def destroy_node(self) -> None:
        """Close the bag (see `BagWriter.close`), then destroy the node."""
        self._writer.close()
        super().destroy_node()


def _topic_arg(spec: str) -> tuple[str, str]:
    name, _, msgtype = spec.partition(':')
    if not name or msgtype.count('/') != 2:
        raise argparse.ArgumentTypeError(f'expected NAME:pkg/msg/Type, got {spec!r}')
    return name, msgtype


def _parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='recorder', description=__doc__.split('\n')[0])
    parser.add_argument('--bag', required=True, help='bag directory to create')
    parser.add_argument('--topic', required=True, action='append', type=_topic_arg,
                        metavar='NAME:TYPE', help='topic to record, e.g. /a:std_msgs/msg/Float64')
    parser.add_argument('--split-seconds', type=float, default=0.5,
                        help='close a bag file after this many wall-clock seconds (default 0.5)')
    return parser.parse_args(argv)


def _drain(executor: SingleThreadedExecutor, recorder: Recorder, budget: float = 10.0) -> None:
    """Take what is still in flight: spin until 0.2 s pass with nothing new (<= `budget` s).

    The bring-up stops the recorder while the publishers still live, so a recorder that
    lags behind catches up here (a publisher's unacknowledged samples die with it)."""
    deadline = time.monotonic() + budget
    idle = 0
    while idle < 4 and time.monotonic() < deadline:
        before = sum(recorder.counts.values())
        executor.spin_once(timeout_sec=0.05)
        idle = idle + 1 if sum(recorder.counts.values()) == before else 0


def main(argv: list[str] | None = None) -> None:
    """Run the recorder; `argv` excludes the program name (default ``sys.argv[1:]``)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parse_args(remove_ros_args(['recorder', *argv])[1:])
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        rclpy.init(args=['recorder', *argv], signal_handler_options=SignalHandlerOptions.NO)
        executor = SingleThreadedExecutor()
        recorder = None
        try:
            recorder = Recorder(args.bag, dict(args.topic), args.split_seconds)
            executor.add_node(recorder)
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.1)
            _drain(executor, recorder)
        finally:
            if recorder is not None:
                executor.remove_node(recorder)
                recorder.destroy_node()
            executor.shutdown()
            rclpy.try_shutdown()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print(json.dumps({'bag': args.bag, 'counts': recorder.counts}), flush=True)


if __name__ == '__main__':
    main()
