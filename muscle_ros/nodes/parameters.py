"""The schema keys a node kind reads, as declared ROS parameters.

A node declares ``config`` (the project YAML, the one file users edit) and every schema
key its kind reads (its record's ``keys``, graph/kinds.py) under its schema name
(``cns.kp``, ``eye.damping``; a muscle node's own entry as ``muscles.direction``), with a
descriptor: type, unit and meaning, the schema's range, read-only unless the schema marks
the key dynamic. Values come from the YAML unless a ROS params file or ``-p`` overrides
them, and the result is validated by the schema like any config. ``cns.targets`` is a flat
double array ``[t0, θ0, t1, θ1, …]``.

:func:`rules` reads the ``-p`` rules and ``--params-file`` entries of a command line as rcl
and rclpy would type them, and :func:`check_scoped` the ones for some nodes only, so that
``muscle-ros up`` checks them (and puts those for every node in its config) before
anything starts.
"""
from __future__ import annotations

import math
import re
from typing import NamedTuple

import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult

from ..graph.build import muscle_entry
from ..graph.kinds import kind as kind_record
from ..graph.schema import (MUSCLE, SCHEMA, Config, ConfigError, default_config, load, overlay,
                            validate)
from ..graph.topology import Topology

TYPES = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
         bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING,
         list: ParameterType.PARAMETER_DOUBLE_ARRAY}
SET_BY_BRINGUP = ("config", "conducted", "expect_recorder", "muscle")
"""What ``muscle-ros up`` gives every node itself: a ``-p`` of one is refused there."""


def _table(section: str) -> dict:
    """The schema's fields of ``section`` (``muscles``: one muscle entry's)."""
    return MUSCLE if section == "muscles" else SCHEMA[section]


def fields(kind: str, keys=None) -> dict:
    """``section.key`` → schema Field, for every key ``kind`` reads (or of ``keys``)."""
    out = {}
    for pattern in kind_record(kind).keys if keys is None else keys:
        section, _, key = pattern.partition(".")
        table = _table(section)
        keys = [k for k in table if k != "name"] if key == "*" else [key]
        out.update({f"{section}.{k}": table[k] for k in keys})
    return out


def _section(config: Config, section: str, muscle: str | None) -> dict:
    return muscle_entry(config, muscle) if section == "muscles" else getattr(config, section)


def to_parameter(value):
    if isinstance(value, list):                         # cns.targets: [[t, θ], …] → flat
        return [float(x) for pair in value for x in pair]
    return value


def from_parameter(name: str, value):
    if name == "cns.targets":
        value = list(value)
        if len(value) % 2:
            raise ConfigError(f"{name}: expected pairs [t0, θ0, t1, θ1, …], got {len(value)} values")
        return [[value[i], value[i + 1]] for i in range(0, len(value), 2)]
    return value


def descriptor(name: str, field) -> ParameterDescriptor:
    unit = f" [{field.unit}]" if field.unit else ""
    return ParameterDescriptor(name=name, type=TYPES[field.type],
                               description=f"{field.doc}{unit}",
                               additional_constraints=field.check_doc,
                               read_only=not field.dynamic)


def apply(config: Config, values: dict, muscle: str | None) -> Config:
    """``config`` with ``{section.key: value}`` put in; validated by the schema."""
    data = config.as_dict()
    for name, value in values.items():
        section, key = name.split(".", 1)
        if section == "muscles":
            next(m for m in data["muscles"] if m["name"] == muscle)[key] = value
        else:
            data[section][key] = value
    return validate(data, config.source)


def declare(node, kind: str, keys=None) -> tuple[Config, str | None]:
    """Declare ``config``, ``muscle`` (per-muscle kinds) and the kind's schema keys (or
    ``keys``); → (validated Config, muscle name). A missing or unknown muscle is a
    ConfigError."""
    path = node.declare_parameter(
        "config", default_config(),
        ParameterDescriptor(description="project YAML (README § Parameters)", read_only=True)).value
    config = load(path)
    muscle = None
    if kind_record(kind).per_muscle:
        muscle = node.declare_parameter(
            "muscle", "", ParameterDescriptor(description="which muscle of the config",
                                              read_only=True)).value
        names = ", ".join(m["name"] for m in config.muscles)
        if not muscle:
            raise ConfigError(f"a {kind} node needs -p muscle:=NAME (one of {names})")
        muscle_entry(config, muscle)
    values = {}
    for name, field in fields(kind, keys).items():
        section, key = name.split(".", 1)
        default = to_parameter(_section(config, section, muscle)[key])
        value = node.declare_parameter(name, default, descriptor(name, field)).value
        values[name] = from_parameter(name, value)
    return apply(config, values, muscle), muscle


def on_set(node, kind: str, muscle: str | None, rebuild, keys=None):
    """A parameter callback: a new value of a dynamic key is validated by the schema and
    handed to ``rebuild(config)``; anything else is refused with the reason."""
    known = fields(kind, keys)

    def callback(params) -> SetParametersResult:
        values = {}
        for p in params:
            if p.name not in known:
                continue                                 # use_sim_time and the like
            try:
                values[p.name] = from_parameter(p.name, p.value)
            except ConfigError as err:
                return SetParametersResult(successful=False, reason=str(err))
        if not values:
            return SetParametersResult(successful=True)
        try:
            config = apply(node.config, values, muscle)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        rebuild(config)
        return SetParametersResult(successful=True)
    return callback


# --- -p NAME:=VALUE as rcl reads it (rcl_yaml_param_parser/src/parse.c, get_value) --------
ROS_TRUE = ("Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON")
ROS_FALSE = ("N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF")
_INTEGER = re.compile(r"[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")     # strtol, base 0
_INFINITE = re.compile(r"[+-]?(inf|infinity)", re.IGNORECASE)        # what strtod reads as ∞
_SPECIAL = {f"{sign}.{word}": float(f"{sign}inf") for sign in ("", "+", "-")
            for word in ("inf", "Inf", "INF")} | {f".{w}": float("nan") for w in ("nan", "NaN", "NAN")}
_STR_TAG = "tag:yaml.org,2002:str"
_WORDS = {bool: "a bool", int: "an integer", float: "a double", str: "a string"}


def _ros_scalar(event):
    """A YAML scalar as rcl types it: a bool word, else an integer (strtol, base 0, in
    int64), else a double (strtod in range; .nan/.inf), else a string; quoted or
    ``!!str``: a string."""
    text = event.value
    if event.style in ("'", '"') or event.tag == _STR_TAG:
        return text
    if text in ROS_TRUE or text in ROS_FALSE:
        return text in ROS_TRUE
    if _INTEGER.fullmatch(text):
        value = int(text, 8) if re.fullmatch(r"[+-]?0[0-7]+", text) else int(text, 0)
        if -2**63 <= value < 2**63:
            return value
    if text in _SPECIAL:
        return _SPECIAL[text]
    if "_" in text:                                  # float() takes 1_0, strtod does not
        return text
    try:
        value = float.fromhex(text) if "0x" in text.lower() else float(text)
    except (ValueError, OverflowError):
        return text
    overflowed = math.isinf(value) and not _INFINITE.fullmatch(text)
    return text if overflowed else value              # strtod's ERANGE (1e400): a string


def _array(events, text: str) -> list:
    values = [_ros_scalar(e) for e in events]
    if len({type(v) for v in values}) > 1:
        raise ConfigError(f"{text}: an array's values must share one type "
                          f"({', '.join(sorted({_word(v) for v in values}))})")
    return values


class _Pairs(list):
    """A YAML mapping as its (key, value) pairs, in order (rcl merges a key given twice)."""


def _tree(events, i=0):
    """(value, next index) of the YAML node at ``events[i]``: a ScalarEvent, a list of them
    (a flat sequence) or _Pairs of such (a mapping with scalar keys); ConfigError for what
    rcl refuses (an empty plain value, a nested sequence, an alias)."""
    event = events[i]
    if isinstance(event, yaml.ScalarEvent):
        if not (event.value or event.style):
            raise ConfigError("no value (rcl refuses an empty one)")
        return event, i + 1
    if isinstance(event, yaml.SequenceStartEvent):
        j = i + 1
        while isinstance(events[j], yaml.ScalarEvent):
            j += 1
        if not isinstance(events[j], yaml.SequenceEndEvent):
            raise ConfigError("a ROS parameter is a scalar or a flat array")
        return events[i + 1:j], j + 1
    if isinstance(event, yaml.MappingStartEvent):
        pairs, i = _Pairs(), i + 1
        while not isinstance(events[i], yaml.MappingEndEvent):
            if not isinstance(events[i], yaml.ScalarEvent):
                raise ConfigError("a mapping's keys are names")
            key = events[i].value
            value, i = _tree(events, i + 1)
            pairs.append((key, value))
        return pairs, i + 1
    raise ConfigError(f"{type(event).__name__.removesuffix('Event').lower()}: rcl reads "
                      f"no such YAML")


def _events(text: str) -> list:
    try:
        return [e for e in yaml.parse(text) if not isinstance(e, (
            yaml.StreamStartEvent, yaml.StreamEndEvent, yaml.DocumentStartEvent,
            yaml.DocumentEndEvent))]
    except yaml.YAMLError as err:
        raise ConfigError(f"malformed YAML ({str(err).splitlines()[0]})") from None


def ros_value(text: str):
    """The value of a ``-p NAME:=VALUE`` rule as rcl types it: a scalar, or a flow sequence
    of scalars of one type. ConfigError for what rcl refuses."""
    events = _events(text)
    if not events:
        raise ConfigError("no value")
    value, end = _tree(events)
    if end != len(events) or isinstance(value, _Pairs):
        raise ConfigError(f"{text!r}: a ROS parameter is a scalar or a flat array")
    return _value(value, text)


def _value(node, text: str):
    """A parsed value (a ScalarEvent or a list of them) as rcl types it."""
    return _array(node, text) if isinstance(node, list) else _ros_scalar(node)


def _word(value) -> str:
    if isinstance(value, list):
        return f"an array of {_WORDS[type(value[0])].split()[-1]}s" if value else "an empty array"
    return _WORDS[type(value)]


def _typed(name: str, field, value, text: str):
    """``value`` if it has the type ``name`` is declared with (rclpy refuses any other:
    5 is no double, [1, 2] no double array); ConfigError otherwise."""
    if field.type is list:
        ok = isinstance(value, list) and all(type(v) is float for v in value)
    else:
        ok = type(value) is field.type
    if not ok:
        hint = ""
        if field.type is float and type(value) is int:
            hint = f" (write {value}.0)"
        elif field.type is list and isinstance(value, list) and int in map(type, value):
            hint = " (write each as a double: 1.0, not 1)"
        want = "an array of doubles" if field.type is list else _WORDS[field.type]
        raise ConfigError(f"{name} is {want}, {text} reads as {_word(value)}{hint}")
    return from_parameter(name, value)


class Rule(NamedTuple):
    """One rule of a schema key (``-p [NODE:]NAME:=VALUE``, or a params file's entry): the
    key's section and name, its value as the node would have it, the nodes it reaches
    (EVERY_NODE, or a name or pattern: :func:`node_pattern`), the rule's words."""

    section: str
    key: str
    value: object
    node: str
    source: str

    def patch(self, muscle: str = "*") -> dict:
        """The rule as a config overlay (``muscles``: ``muscle``'s entry, ``*``: every one)."""
        entry = {self.key: self.value}
        return {"muscles": {muscle: entry}} if self.section == "muscles" else {self.section: entry}


EVERY_NODE = "/**"
"""The node key of a params file that every node takes (``-p`` without a prefix too)."""


def reaches_every_node(node: str) -> bool:
    """True for a rule's node key that every node takes: ``/**`` (or ``**``)."""
    return node.strip("/") == "**"


def _rule(node: str, name: str, value, text: str, source: str):
    """The Rule of ``name`` (None if outside the schema's sections), ``value`` typed as rcl
    read it and as the declared parameter must be; ConfigError naming ``source``."""
    section, _, key = name.partition(".")
    try:
        if name in SET_BY_BRINGUP:
            raise ConfigError(f"muscle-ros up sets {name} itself"
                              + (" (give the file as its argument)" if name == "config" else ""))
        if section not in SCHEMA or not key:
            return None
        table = _table(section)
        if key not in table or table[key].type not in TYPES or name == "muscles.name":
            raise ConfigError(f"{name} is no ROS parameter of the schema (README § Parameters)")
        if section == "run" and not reaches_every_node(node):
            raise ConfigError(f"{name} is the whole graph's (the conductor reads it too): "
                              f"give it to every node ({EVERY_NODE}, or -p without a prefix)")
        return Rule(section, key, _typed(name, table[key], value(), text), node, source)
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None


def _command_line_rule(rule: str):
    source = f"--ros-args -p {rule}"
    name, sep, text = rule.partition(":=")
    node, _, name = name.rpartition(":")
    if not sep:
        raise ConfigError(f"{source}: expected [NODE:]NAME:=VALUE")
    if node and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", node):
        raise ConfigError(f"{source}: a -p prefix is a node's name (rcl refuses {node!r}): "
                          f"use --params-file for a pattern or a namespace")
    return _rule(node or EVERY_NODE, name, lambda: ros_value(text), text, source)


def _flat(pairs: _Pairs, prefix: str = "") -> list:
    """rcl's parameter names of a nested ``ros__parameters`` mapping, with their values:
    ``{cns: {kp: …}}`` is ``cns.kp``."""
    out = []
    for key, value in pairs:
        name = f"{prefix}{key}"
        if isinstance(value, _Pairs) and not value:
            raise ConfigError(f"{name}: an empty mapping is no value")
        out += _flat(value, f"{name}.") if isinstance(value, _Pairs) else [(name, value)]
    return out


def _node_entries(pairs: _Pairs, node: str = "") -> list:
    """[(node key, its ros__parameters)] of a params file's mapping; nested node keys are
    joined as rcl joins them (``left: {eye: …}`` is ``left/eye``)."""
    out = []
    for key, value in pairs:
        if not isinstance(value, _Pairs) or (key == "ros__parameters" and not node):
            raise ConfigError("not a ROS params file (NODE: {ros__parameters: {NAME: VALUE}})")
        if key == "ros__parameters":
            out.append((node, value))
        else:
            out += _node_entries(value, f"{node.rstrip('/')}/{key.lstrip('/')}" if node else key)
    return out


def _file_rules(path: str) -> list:
    """The rules of a ROS params file (``NODE: {ros__parameters: {...}}``, every YAML
    document of it), in file order."""
    source = f"--params-file {path}"
    try:
        with open(path, encoding="utf-8") as fh:
            events = _events(fh.read())
        entries, i = [], 0
        while i < len(events):
            tree, i = _tree(events, i)
            if not isinstance(tree, _Pairs):
                raise ConfigError("not a ROS params file (NODE: {ros__parameters: {NAME: VALUE}})")
            entries += [(node, _flat(params)) for node, params in _node_entries(tree)]
    except OSError as err:
        raise ConfigError(f"{source}: {err.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{source}: not UTF-8 text") from None
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    out = []
    for node, params in entries:
        for name, value in params:
            shown = (value.value if not isinstance(value, list)
                     else "[" + ", ".join(e.value for e in value) + "]")
            rule = _rule(node, name, lambda v=value, t=shown: _value(v, t), shown,
                         f"{source}: {node}: {name}")
            if rule is not None:
                out.append(rule)
    return out


def rules(ros_args) -> list:
    """The rules of ``ros_args`` that set a schema key, from ``-p``/``--param`` and from the
    files of ``--params-file``, in the order rcl applies them (a later one wins), typed as
    rcl and rclpy would type them. ConfigError (naming the rule) for a value of another
    type, a key the schema does not have, a muscle's name, what ``muscle-ros up`` sets
    itself, a -p prefix rcl refuses and a params file it cannot read. Names outside the
    schema's sections (``use_sim_time``, …) are left to the nodes."""
    ros_args = list(ros_args)
    out = []
    for flag, arg in zip(ros_args, ros_args[1:]):
        if flag in ("-p", "--param"):
            out.append(_command_line_rule(arg))
        elif flag == "--params-file":
            out += _file_rules(arg)
    return [rule for rule in out if rule is not None]


def node_pattern(node: str) -> re.Pattern:
    """What a rule's node matches, as rclpy does it: the node's full name (``eye`` is
    ``/eye``, not ``/left/eye``), ``*`` one name, ``**`` any."""
    parts = node.lstrip("/").split("/")
    return re.compile("".join("(/[^/]+)*" if p == "**" else "/[^/]+" if p == "*"
                              else "/" + re.escape(p) for p in parts))


def check_scoped(config: Config, given) -> None:
    """ConfigError for a rule of ``given`` (:func:`rules`, in command-line order) that
    reaches some nodes only (``-p NODE:NAME:=…``, a params file's ``/left/eye``) if it
    reaches no node of the graph, none that has its parameter, or one that would refuse it
    and takes no later rule of that key. It is checked on the config, not put in: the
    other nodes do not take it."""
    if all(reaches_every_node(rule.node) for rule in given):
        return
    topology = Topology(config)
    full = {spec.name: f"{topology.namespace}/{spec.name}" for spec in topology.nodes}
    reached_by = [[spec for spec in topology.nodes
                   if reaches_every_node(rule.node)
                   or node_pattern(rule.node).fullmatch(full[spec.name])] for rule in given]
    for index, rule in enumerate(given):
        if reaches_every_node(rule.node):
            continue
        name = f"{rule.section}.{rule.key}"
        reached = reached_by[index]
        having = [spec for spec in reached if name in fields(spec.kind)]
        if not reached:
            raise ConfigError(f"{rule.source}: {rule.node} reaches no node of the graph (its "
                              f"nodes: {', '.join(full.values())})")
        if not having:
            raise ConfigError(f"{rule.source}: no node that {rule.node} reaches has the "
                              f"parameter {name} ({', '.join(full[n.name] for n in reached)})")
        replaced = {spec.name for later, nodes in zip(given[index + 1:], reached_by[index + 1:])
                    if (later.section, later.key) == (rule.section, rule.key) for spec in nodes}
        for spec in having:
            if spec.name not in replaced:                  # else a later rule wins there
                validate(overlay(config.as_dict(), rule.patch(spec.muscle or "*"), rule.source),
                         rule.source)
