"""The bring-up: starts the node graph from one YAML file, supervises it, stops it cleanly.

In place of a launch file (there are no launch wheels): validate the whole config before
anything starts (exit 2 with one message naming file and key), start every node as its
own process (or all in one, ``run.layout: single``) with its ROS parameters, let the
conductor wait for discovery and run for ``run.duration_s``, then stop every child so
that the bag is finalized: the conductor first (stepped: no new tick, the graph goes
quiet; realtime: together with the nodes, which publish on their own timers), then the
nodes (each exits once the recorder and its other readers acknowledged all it published,
see ``nodes.common.spin``), then the recorder (it takes what was delivered). A
child that dies is named at once (within POLL_S) with its exit status, the rest are
stopped, the bag closed, the log tail shown; exit 1. SIGINT or SIGTERM stops the graph in
the same order; exit 0. Children run in their own process groups (a Ctrl-C reaches only
the bring-up, which stops them in order) with PR_SET_PDEATHSIG = SIGTERM, so a SIGKILLed
bring-up takes its children (and the recorder, which closes its bag on SIGTERM) with it.

At the end it reads every node's exit report (one JSON line, see
``BlockNode.fault_report``): the bad input each block handled, and what each published,
compared with the recorder's counts — in stepped mode a message missing from the bag is
an error (exit 1), in realtime mode the drops are reported (docs/reliability.md).
"""
from __future__ import annotations

import argparse
import ctypes
import functools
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
NODE_STOP_TIMEOUT_S = 10.0       # > nodes.common.ACK_BUDGET_S + the exit, under load
RECORDER_TIMEOUT_S = 15.0


# Fast DDS writers announce what they hold every heartbeat period (default 3 s): a reader
# repairs a lost sample, and acknowledges, only then. 100 ms: a lost sample stalls a
# stepped tick ≤ 0.1 s, and a node's exit wait for acknowledgements is ≈ 0.1 s instead of
# ≈ 3 s (nodes.common.spin). A profiles file of the user's own is left in force.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="muscle_ros_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


def _die_with_parent(parent: int):
    """preexec_fn: own process group; SIGTERM when the bring-up dies (also if it already has)."""
    os.setpgid(0, 0)
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def _print(message: str):
    print(message, flush=True)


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
                                         stdout=out, stderr=err,
                                         preexec_fn=functools.partial(_die_with_parent,
                                                                      os.getpid()))

    def json_lines(self) -> list:
        """Every complete JSON line of its stdout (a line cut by a kill is skipped)."""
        lines = []
        for line in self.out.read_text(errors="replace").splitlines():
            if line.startswith("{"):
                try:
                    lines.append(json.loads(line))
                except json.JSONDecodeError:
                    pass
        return lines

    def json_line(self) -> dict | None:
        """Its summary: the last JSON line that is not a node's exit report."""
        summaries = [d for d in self.json_lines() if "node" not in d]
        return summaries[-1] if summaries else None

    def node_reports(self) -> list:
        """The exit reports of the nodes it ran (``BlockNode.fault_report``)."""
        return [d for d in self.json_lines() if "node" in d]

    def status(self) -> str:
        code = self.proc.returncode
        return f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"

    def tail(self, n=8) -> str:
        lines = self.log.read_text(errors="replace").splitlines()[-n:]
        return "\n".join(f"    {line}" for line in lines)

    def stop(self, sig=signal.SIGINT, timeout=STOP_TIMEOUT_S):
        stop_all([self], sig, timeout)


def stop_all(children, sig=signal.SIGINT, timeout=STOP_TIMEOUT_S):
    """Signal every running child at once, wait up to ``timeout`` s, SIGKILL the rest."""
    running = [c for c in children if c.proc is not None and c.proc.poll() is None]
    for child in running:
        child.proc.send_signal(sig)
    deadline = time.monotonic() + timeout
    for child in running:
        try:
            child.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.proc.kill()
            child.proc.wait()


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
       rate=None, log=_print) -> int:
    """Run the graph; → exit code (0 done or interrupted, 1 a child failed, 2 bad config)."""
    try:
        config = resolve(config_path, mode, duration, rate, controller, layout)
        record = Path(record) if record else None
        if record is not None and record.exists():
            raise ConfigError(f"--record {record}: exists (the recorder writes a new bag)")
        run_dir = Path(tempfile.mkdtemp(prefix="muscle_ros_"))
        resolved = run_dir / "config.yaml"
        try:                                  # every check before anything is started
            argvs = commands(config, resolved, record)
        except ConfigError as err:
            shutil.rmtree(run_dir)
            raise ConfigError(f"{config_path}: {err}") from None
        resolved.write_text(yaml.safe_dump(config.as_dict(), sort_keys=False))
    except ConfigError as err:
        log(f"error: {err}")
        return 2
    stop_requested = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: stop_requested.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    env = environment(config)
    if not (env.get("FASTRTPS_DEFAULT_PROFILES_FILE") or env.get("FASTDDS_DEFAULT_PROFILES_FILE")):
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(run_dir / "fastdds.xml")
        (run_dir / "fastdds.xml").write_text(FASTDDS_PROFILE)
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
            log(f"error: node {failed.name} died ({failed.status()}); stopping the graph")
            break
        if stop_requested:
            log(f"{signal.Signals(stop_requested[0]).name}: stopping the graph")
    finally:
        nodes = [c for c in children if c is not conductor and c is not recorder]
        if config.run["mode"] == "stepped":
            conductor.stop()                  # no new tick: the graph goes quiet
        # realtime: the nodes publish on their own timers, stop them with the conductor;
        # each waits (≤ common.ACK_BUDGET_S) until its readers acknowledged what it sent
        stop_all([conductor, *nodes], timeout=NODE_STOP_TIMEOUT_S)
        if recorder is not None:              # takes what was delivered, closes the bag
            recorder.stop(timeout=RECORDER_TIMEOUT_S)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if failed is not None:
        log(f"error: stopped the graph after node {failed.name} died. "
            f"Log {failed.log}:\n{failed.tail()}")
        return 1
    reports = [r for c in children for r in c.node_reports()]
    bad = {r["node"]: handled for r in reports
           if (handled := {k: v for k, v in {**r["counters"], "malformed": r["malformed"]}.items()
                           if v})}
    if bad:
        log(f"bad input handled (docs/reliability.md): {json.dumps(bad)}")
    summary = conductor.json_line()
    rates = [r["rate_hz"] for r in reports if r.get("rate_hz")]
    if summary and summary.get("mode") == "realtime":
        log(f"done: {summary['wall_s']:.2f} s wall"
            + (f"; the nodes stepped at {min(rates):.0f}–{max(rates):.0f} Hz of the "
               f"{config.run['rate_hz']:g} Hz requested" if rates else ""))
    elif summary:
        log(f"done: {summary['ticks']} ticks in {summary['wall_s']:.2f} s wall")
    if recorder is not None:
        report = recorder.json_line()
        if report is None:
            log(f"error: recorder gave no summary ({recorder.status()}); log {recorder.log}")
            return 1
        log(f"bag: {report['bag']} ({sum(report['counts'].values())} messages)")
        published = {t: n for r in reports for t, n in r["published"].items()}
        missing = {t: n - report["counts"].get(t, 0) for t, n in published.items()
                   if n != report["counts"].get(t, 0)}
        if published:                         # the nodes that exited cleanly (a report each)
            total = sum(published.values())
            log(f"recorded {total - sum(missing.values())} of the {total} messages published "
                f"on {len(published)} topics" + (f"; not in the bag: {missing}" if missing else ""))
        if config.run["mode"] == "stepped" and missing:
            log(f"error: stepped run lost messages: {missing}")
            return 1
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
