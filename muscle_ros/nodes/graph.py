"""`graph` executable: several nodes of the topology in one process.

Without ``--group`` (``run.layout: single``): every node, the conductor and its target
included — same nodes, same topics, one executor: no inter-process hops on 2 cores. With
``--group NAME`` (``run.layout: groups``): the nodes of ``run.groups.NAME``, no conductor.
The group is a plain argument before ``--ros-args``: a ``-p`` there reaches every node of
the process.
"""
from __future__ import annotations

import argparse
import sys

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from ..graph.schema import ConfigError, default_config, load
from ..graph.topology import Topology
from .block_node import BlockNode
from .common import spin
from .conductor import Conductor


def group_nodes(group: str) -> list:
    """The BlockNodes of ``group`` of the config the process's ``config`` parameter names
    (read by a short-lived node with no parameter services, rosout or publishers)."""
    probe = Node(f"{group}_group", start_parameter_services=False, enable_rosout=False)
    try:
        path = probe.declare_parameter("config", default_config(), ParameterDescriptor(
            read_only=True)).value
        wiring = probe.declare_parameter("wiring", "", ParameterDescriptor(
            read_only=True)).value
    finally:
        probe.destroy_node()
    config = load(path)
    if group not in config.run["groups"]:
        raise ConfigError(f"{config.source}: --group {group}: no such group in run.groups "
                          f"(have: {', '.join(config.run['groups']) or 'none'})")
    # one for every node of the process; from the bring-up's wiring, each builds its block
    topology = Topology.load_wiring(config, wiring) if wiring else Topology(config)
    return [BlockNode(spec.kind, spec.name, spec.muscle, topology=topology)
            for spec in topology.processes[group]]


def main(argv=None):
    argv = sys.argv if argv is None else argv
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    parser = argparse.ArgumentParser(prog="graph", description=__doc__.splitlines()[0])
    parser.add_argument("--group", metavar="NAME", help="only the nodes of run.groups.NAME")
    group = parser.parse_args(own).group

    def make():
        if group is not None:
            return group_nodes(group)
        conductor = Conductor()
        nodes = [BlockNode(spec.kind, spec.name, spec.muscle, topology=conductor.topology)
                 for spec in conductor.topology.nodes if spec.kind != "target"]
        return [conductor, conductor.target, *nodes]
    raise SystemExit(spin(make, argv))


if __name__ == "__main__":
    main()
