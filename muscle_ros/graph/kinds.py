"""The node kinds: one :class:`NodeKind` record each, and the block contract.

A kind's record says everything the rest of the code needs about it: its name (and
executable), whether there is one node per muscle, when a config has it, the schema keys
its node reads (its ROS parameters), its builder (config → block, as the offline
simulator and the node build it), its place in the topology and its columns in the
offline CSV. The kind tables (:func:`kinds`, :func:`kind`), the topology's nodes, the
node executables and the CSV's optional columns are read from these records only.

A record is registered beside its builder with :func:`register_kind`, as Nengo registers
a builder per type (``@Builder.register``). The built-in kinds are in
:mod:`muscle_ros.graph.build`; a package outside this one adds a kind by naming the module
that registers it in an entry point of group :data:`PLUGIN_GROUP`.

No rclpy here (graph/ stays ROS-free) and no numpy: the built-in records come with
graph/build.py, which imports the blocks, so setup.py lists the executables itself and
test/test_packaging.py checks that list against the records.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

PLUGIN_GROUP = "muscle_ros.kinds"
"""Entry points of this group name modules that register node kinds when imported."""


@runtime_checkable
class Block(Protocol):
    """What every block offers (graph/blocks.py's module doc): a ``name`` (its node's),
    ``inputs`` and ``outputs`` ({key: Port}, at least one output) and two pure functions."""

    name: str
    inputs: dict
    outputs: dict

    def initial_state(self) -> Any: ...

    def initial_outputs(self, state) -> dict: ...

    def step(self, state, inputs: dict, dt: float) -> tuple: ...


class BlockContractError(TypeError):
    """A kind's builder made a block that breaks :class:`Block`; the message says how."""


def _always(config) -> bool:
    return True


@dataclass(frozen=True)
class NodeKind:
    """One node kind (module doc). ``build`` takes ``(config)``, or ``(config, muscle)``
    for a ``per_muscle`` kind; ``order`` places its nodes in the topology (per-muscle kinds
    next to each other run muscle by muscle); ``columns``: offline CSV column → relative
    topic (``{m}``: the muscle), written when the run has the topic; ``executable``: whether
    ``ros2 run muscle_ros <name>`` runs it (the target runs in the conductor's process);
    ``tick_ratio``: ticks of ``run.rate_hz`` per step of its block, the default of its
    nodes (``run.tick_ratio`` names a node to give it another; docs/running.md §
    Multi-rate)."""

    name: str
    build: Callable
    keys: tuple
    order: int
    per_muscle: bool = False
    enabled: Callable = _always
    executable: bool = True
    columns: Mapping[str, str] = field(default_factory=dict)
    tick_ratio: int = 1

    def __post_init__(self):
        if isinstance(self.tick_ratio, bool) or not isinstance(self.tick_ratio, int) \
                or self.tick_ratio < 1:
            raise ValueError(f"node kind {self.name!r}: tick_ratio {self.tick_ratio!r} is not "
                             f"a whole number >= 1")

    def make(self, config, muscle: str | None = None):
        """The block of one node of this kind, checked against :class:`Block`."""
        block = self.build(config, muscle) if self.per_muscle else self.build(config)
        check_block(self.name, block)
        return block


_REGISTRY: dict = {}
_loaded = False


def register_kind(name: str, **record):
    """Decorator of a builder: registers ``NodeKind(name, builder, **record)``. A name
    registered twice is an error (two modules claiming one kind)."""
    def decorator(builder):
        if name in _REGISTRY:
            raise ValueError(f"node kind {name!r} registered twice ({_REGISTRY[name].build} "
                             f"and {builder})")
        _REGISTRY[name] = NodeKind(name, builder, **record)
        return builder
    return decorator


def _load() -> None:
    """Import the built-in kinds and the modules of :data:`PLUGIN_GROUP`, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    importlib.import_module("muscle_ros.graph.build")
    for point in entry_points(group=PLUGIN_GROUP):
        point.load()


def kinds() -> list:
    """Every registered NodeKind, in topology order."""
    _load()
    return sorted(_REGISTRY.values(), key=lambda k: k.order)


def kind(name: str) -> NodeKind:
    """The record of kind ``name``; KeyError naming the kinds there are."""
    _load()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"no node kind {name!r} (kinds: {', '.join(_REGISTRY)})") from None


def check_block(kind_name: str, block) -> None:
    """BlockContractError unless ``block`` offers :class:`Block`: a str name, ports in
    dicts, at least one output (a node's progress is its first output), the three
    functions, and initial outputs with exactly the output keys (tried, as Nengo tries
    ``make_step`` when an operator is added)."""
    what = type(block).__name__
    problems = []
    if not isinstance(block, Block):
        problems.append("it lacks " + ", ".join(
            a for a in ("name", "inputs", "outputs", "initial_state", "initial_outputs",
                        "step") if not hasattr(block, a)))
    else:
        if not isinstance(block.name, str) or not block.name:
            problems.append(f"name {block.name!r} is no node name")
        for ports in ("inputs", "outputs"):
            table = getattr(block, ports)
            if not isinstance(table, dict) or not all(
                    hasattr(p, "topic") and hasattr(p, "kind") for p in table.values()):
                problems.append(f"{ports} is no {{key: Port}}")
        if not problems and not block.outputs:
            problems.append("it has no output")
        if not problems:
            keys = set(block.initial_outputs(block.initial_state()))
            if keys != set(block.outputs):
                problems.append(f"initial_outputs gives {sorted(keys)} for the outputs "
                                f"{sorted(block.outputs)}")
    if problems:
        raise BlockContractError(f"node kind {kind_name!r}: its block {what} breaks the block "
                                 f"contract (graph/kinds.py Block): {'; '.join(problems)}")
