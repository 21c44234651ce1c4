"""The bring-up: starts the node graph from one YAML file, supervises it, stops it cleanly.

In place of a launch file (there are no launch wheels): validate the whole config before
anything starts (exit 2 with one message naming file and key), start every node as its
own process (or all in one, ``run.layout: single``) with its ROS parameters, let the
conductor wait for discovery and run for ``run.duration_s``, then stop every child and
the recorder last, so that the bag is finalized. A child that dies is named with its exit
status and log tail, the rest are stopped, the bag closed; exit 1. Children get
PR_SET_PDEATHSIG = SIGTERM, so a SIGKILLed bring-up takes its children (and the
recorder, which closes its bag on SIGTERM) with it.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from .graph.build import all_blocks
from .graph.schema import ConfigError, load, validate

POLL_S = 0.05
STOP_TIMEOUT_S = 5.0
RECORDER_TIMEOUT_S = 15.0


def _die_with_parent():
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG


@dataclass
class Child:
    """One child process; stdout (its JSON summary) and stderr (its log) go to files."""

    name: str
    argv: list
    log: Path
    proc: subprocess.Popen | None = None

    @property
    def out(self) -> Path:
        return self.log.with_suffix(".out")

    def start(self, env):
        with open(self.out, "w") as out, open(self.log, "w") as err:
            self.proc = subprocess.Popen(self.argv, env=env, stdin=subprocess.DEVNULL,
                                         stdout=out, stderr=err, preexec_fn=_die_with_parent)

    def json_line(self) -> dict | None:
        for line in reversed(self.out.read_text(errors="replace").splitlines()):
            if line.startswith("{"):
                return json.loads(line)
        return None

    def status(self) -> str:
        code = self.proc.returncode
        return f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"

    def tail(self, n=8) -> str:
        lines = self.log.read_text(errors="replace").splitlines()[-n:]
        return "\n".join(f"    {line}" for line in lines)

    def stop(self, sig=signal.SIGINT, timeout=STOP_TIMEOUT_S):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _node(module: str, name: str | None, config_path: Path, **params) -> list:
    """argv of one of our node executables; ``name`` remaps a single-node process's name."""
    argv = [sys.executable, "-m", f"muscle_ros.nodes.{module}", "--ros-args",
            "-p", f"config:={config_path}"]
    if name:
        argv += ["-r", f"__node:={name}"]
    for key, value in params.items():
        argv += ["-p", f"{key}:={value}"]
    return argv


def controller_command(controller: str, config_path: Path, params: dict) -> list:
    """argv of the CNS slot: ``cns`` (ours), a path or an executable on PATH."""
    if controller == "cns":
        return _node("cns", "cns", config_path, **params)
    exe = controller if os.sep in controller else shutil.which(controller)
    if not exe or not os.access(exe, os.X_OK):
        raise ConfigError(f"run.controller: no executable {controller!r} (a path, a name on "
                          f"PATH, `cns` or `none`)")
    argv = [exe, "--ros-args", "-r", "__node:=cns", "-p", f"config:={config_path}"]
    return argv + [arg for key, value in params.items() for arg in ("-p", f"{key}:={value}")]


def commands(config, config_path: Path, record: Path | None) -> dict:
    """name → argv of every child process, conductor first."""
    children = {}
    params = {"expect_recorder": str(record is not None).lower()}   # nodes wait for its match
    controller = config.run["controller"]
    if config.run["layout"] == "single":
        children["graph"] = _node("graph", None, config_path, **params)
        if controller not in ("cns", "none"):
            children["cns"] = controller_command(controller, config_path, params)
    else:
        children["conductor"] = _node("conductor", None, config_path, **params)
        if controller != "none":
            children["cns"] = controller_command(controller, config_path, params)
        for m in config.muscles:
            children[m["name"]] = _node("muscle", m["name"], config_path, muscle=m["name"], **params)
            children[f"{m['name']}_spindle"] = _node("spindle", f"{m['name']}_spindle",
                                                     config_path, muscle=m["name"], **params)
        children["eye"] = _node("eye", "eye", config_path, **params)
    if record is not None:
        topics = {p.topic: ("sensor_msgs/msg/JointState" if p.kind == "joint"
                            else "std_msgs/msg/Float64")
                  for b in all_blocks(config) for p in b.outputs.values()}
        topics["/clock"] = "rosgraph_msgs/msg/Clock"     # ticks, or the realtime start
        argv = [sys.executable, "-m", "muscle_ros.nodes.recorder", "--bag", str(record),
                "--split-seconds", repr(config.run["split_s"])]
        for topic, msgtype in topics.items():
            argv += ["--topic", f"{topic}:{msgtype}"]
        children["recorder"] = argv
    return children


def environment(config) -> dict:
    env = dict(os.environ)                       # keeps LD_LIBRARY_PATH for the ROS wheels
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", config.run["discovery_range"])
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        env["AMENT_PREFIX_PATH"] = os.pathsep.join([*prefixes, sys.prefix])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def resolve(config_path, mode=None, duration=None, rate=None, controller=None, layout=None):
    """Load and validate the file, then apply the command-line overrides (validated too)."""
    config = load(config_path)
    data = config.as_dict()
    overrides = {"mode": mode, "duration_s": duration, "rate_hz": rate,
                 "controller": controller, "layout": layout}
    data["run"].update({k: v for k, v in overrides.items() if v is not None})
    return validate(data, str(config_path))


def up(config_path, mode=None, duration=None, record=None, controller=None, layout=None,
       rate=None, log=print) -> int:
    """Run the graph; → exit code (0 done or interrupted, 1 a child failed, 2 bad config)."""
    try:
        config = resolve(config_path, mode, duration, rate, controller, layout)
        record = Path(record) if record else None
        if record is not None and record.exists():
            raise ConfigError(f"--record {record}: exists (the recorder writes a new bag)")
        run_dir = Path(tempfile.mkdtemp(prefix="muscle_ros_"))
        resolved = run_dir / "config.yaml"
        resolved.write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
        argvs = commands(config, resolved, record)
    except ConfigError as err:
        log(f"error: {err}")
        return 2
    stop_requested = []
    previous = {sig: signal.signal(sig, lambda *_: stop_requested.append(sig))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    env = environment(config)
    children = [Child(name, argv, run_dir / f"{name}.log") for name, argv in argvs.items()]
    conductor = children[0]
    recorder = next((c for c in children if c.name == "recorder"), None)
    log(f"muscle_ros: {config.run['mode']} run of {config.run['duration_s']} s, "
        f"{len(children)} processes, logs in {run_dir}")
    failed = None
    try:
        for child in children:
            child.start(env)
        while not stop_requested:
            time.sleep(POLL_S)
            for child in children:
                if child.proc.poll() is not None:
                    break
            else:
                continue
            if child is conductor and child.proc.returncode == 0:
                break
            failed = child
            break
    finally:
        conductor.stop()                      # no new tick: the graph goes quiet
        if recorder is not None:              # drains while the publishers still live
            recorder.stop(timeout=RECORDER_TIMEOUT_S)
        for child in children:
            child.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if failed is not None:
        log(f"error: node {failed.name} died ({failed.status()}); stopped the graph. "
            f"Log {failed.log}:\n{failed.tail()}")
        return 1
    summary = conductor.json_line()
    if summary:
        log(f"done: {summary['ticks']} ticks in {summary['wall_s']:.2f} s wall")
    if recorder is not None:
        report = recorder.json_line()
        if report is None:
            log(f"error: recorder gave no summary ({recorder.status()}); log {recorder.log}")
            return 1
        log(f"bag: {report['bag']} ({sum(report['counts'].values())} messages)")
        if summary and config.run["mode"] == "stepped" and not stop_requested:
            lost = {t: summary["ticks"] - n for t, n in report["counts"].items()
                    if t != "/clock" and n != summary["ticks"]}
            if lost:
                log(f"error: messages missing from the bag: {lost}")
                return 1
    return 0


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("config", help="YAML file (README § Parameters)")
    parser.add_argument("--mode", choices=["realtime", "stepped"])
    parser.add_argument("--duration", type=float, metavar="S")
    parser.add_argument("--rate", type=float, metavar="HZ")
    parser.add_argument("--record", metavar="DIR", help="rosbag2 directory to write (MCAP)")
    parser.add_argument("--controller", metavar="EXECUTABLE|none")
    parser.add_argument("--layout", choices=["processes", "single"])


def main(argv=None):
    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    raise SystemExit(up(args.config, args.mode, args.duration, args.record, args.controller,
                        args.layout, args.rate))


if __name__ == "__main__":
    main()
