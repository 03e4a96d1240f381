"""The graph description: which nodes to start, with what parameters, and what to record.

Parsed from YAML into frozen dataclasses so that a typo in ``config/graph.yaml`` fails at
load time with the offending key named, not half-way through a run.
"""

from __future__ import annotations

import keyword
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

RECORDER_NODE = "bag_recorder"
RECORDER_MODULE = "pgp_bag.recorder"


class GraphConfigError(ValueError):
    """The graph YAML is malformed; the message names the key at fault."""


@dataclass(frozen=True)
class RestartPolicy:
    """Exponential backoff for respawning dead nodes.

    A node that crashes at once would otherwise be restarted in a tight loop; one that ran
    for ``reset_after_s`` is considered healthy again and its next restart is quick.
    """

    initial_delay_s: float = 0.1
    """The first restart of a series comes almost at once: a killed planner must take
    goals again within 2 s (scripts/benchmark_planner_recovery.py)."""
    factor: float = 2.0
    max_delay_s: float = 8.0
    reset_after_s: float = 10.0

    def delay(self, consecutive_failures: int) -> float:
        """Delay before restart number ``consecutive_failures`` (1-based) of a series."""
        growth = self.factor ** (consecutive_failures - 1)
        return min(self.max_delay_s, self.initial_delay_s * growth)


@dataclass(frozen=True)
class NodeSpec:
    """One node process: ``python -m <module> --ros-args -r __node:=<name> --params-file``."""

    name: str
    module: str
    parameters: dict[str, Any] = field(default_factory=dict)
    respawn: bool = True
    # Extra environment variables for this node only (e.g. OMP_NUM_THREADS).
    env: dict[str, str] = field(default_factory=dict)
    # Arguments placed before --ros-args, for modules that take their own options.
    args: tuple[str, ...] = ()
    # Scheduling niceness added to the launcher's (0-19): a node off the critical path
    # (perception at 1 Hz while the planner searches) yields the CPU to the others.
    nice: int = 0
    # A lifecycle node: started with autostart false, then configured and activated by
    # the launcher (pgp_launch/lifecycle.py), also after each restart.
    managed: bool = False
    # Managed nodes listed earlier that must be active before this one is configured: a
    # node whose models the first step needs later (the planner's three processes load
    # torch and PyBullet) leaves the 2 cores to one the first step waits on (perception,
    # which loads in ~4 s alone and took ~13 s beside the planner's load).
    configure_after: tuple[str, ...] = ()


@dataclass(frozen=True)
class RecordConfig:
    """The optional bag recording of a run, done by one more supervised process."""

    enable: bool = False
    # Topic names, or empty for every topic discovered in the graph.
    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ("/parameter_events", "/rosout")
    # Each run writes <output>/<run id>/ (a rosbag2 folder: metadata.yaml + .mcap).
    output: Path = Path("runs/bags")
    # The recording profile: per-topic rate caps in Hz (the recorder's --max-rate).
    max_rate_hz: tuple[tuple[str, float], ...] = ()
    # Chunk compression: zstd, lz4 or none (the recorder's --compression).
    compression: str = "zstd"


@dataclass(frozen=True)
class GraphConfig:
    """A whole graph: nodes, options every node shares, recording, time limits."""

    nodes: tuple[NodeSpec, ...]
    shared: dict[str, Any] = field(default_factory=dict)
    """Graph-wide facts (scenario, camera.*) given to every node as parameters under
    these (dotted) names; no node entry may set one of them itself."""
    use_sim_time: bool = False
    # The node that publishes /clock; it is the one node not given use_sim_time.
    clock_publisher: str | None = None
    record: RecordConfig = field(default_factory=RecordConfig)
    restart: RestartPolicy = field(default_factory=RestartPolicy)
    ready_timeout_s: float = 30.0
    # How long a managed node may take to configure and activate (it loads its models),
    # counted from the start of its bring-up; managed nodes come up in parallel, each
    # once the nodes of its configure_after are active.
    configure_timeout_s: float = 180.0
    # SIGTERM to SIGKILL grace period when stopping.
    stop_timeout_s: float = 5.0
    log_root: Path = Path("logs")

    def with_record(self, enable: bool) -> GraphConfig:
        """This config with recording switched on or off (for --record / --no-record)."""
        return replace(self, record=replace(self.record, enable=enable))

    def with_parameter(self, node: str, key: str, value: Any) -> GraphConfig:
        """This config with one node parameter set (for --param NODE.KEY=VALUE)."""
        if node not in {n.name for n in self.nodes}:
            raise GraphConfigError(f"--param: no node named {node!r}")
        nodes = tuple(
            replace(n, parameters={**n.parameters, key: value}) if n.name == node else n
            for n in self.nodes
        )
        return replace(self, nodes=nodes)

    def with_shared(self, key: str, value: Any) -> GraphConfig:
        """This config with one graph-wide fact set (e.g. the demo's scenario)."""
        return replace(self, shared={**self.shared, key: value})

    def node_parameters(self, spec: NodeSpec) -> dict[str, Any]:
        """The ROS parameters ``spec`` is started with, global options and the shared
        facts included (the recorder gets none)."""
        params: dict[str, Any] = {}
        if self.use_sim_time and spec.name != self.clock_publisher and spec.name != RECORDER_NODE:
            params["use_sim_time"] = True
        if spec.name != RECORDER_NODE:
            params.update(self.shared)
        params.update(spec.parameters)
        if spec.managed:
            params["autostart"] = False
        return params

    def recorder_spec(self, bag_path: Path) -> NodeSpec:
        """The recorder as a node of the graph, writing ``bag_path``."""
        args = ["--output", str(bag_path)]
        if self.record.topics:
            args += ["--topics", *self.record.topics]
        if self.record.exclude:
            args += ["--exclude", *self.record.exclude]
        if self.record.max_rate_hz:
            args += ["--max-rate", *(f"{t}:{hz:g}" for t, hz in self.record.max_rate_hz)]
        args += ["--compression", self.record.compression]
        # Not respawned: a second recorder would need a second bag, which hides the gap.
        return NodeSpec(name=RECORDER_NODE, module=RECORDER_MODULE, respawn=False, args=tuple(args))


def _check_keys(where: str, data: dict[str, Any], allowed: set[str]) -> None:
    if unknown := sorted(set(data) - allowed):
        raise GraphConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise GraphConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
    return value


def _node(index: int, data: Any) -> NodeSpec:
    where = f"nodes[{index}]"
    data = _mapping(where, data)
    _check_keys(where, data, {"name", "module", "parameters", "respawn", "env", "args", "nice",
                              "managed", "configure_after"})
    for key in ("name", "module"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise GraphConfigError(f"{where}: '{key}' must be a non-empty string")
    name = data["name"]
    if not name.isidentifier() or keyword.iskeyword(name):
        raise GraphConfigError(f"{where}: node name {name!r} is not a valid ROS node name")
    nice = data.get("nice", 0)
    if isinstance(nice, bool) or not isinstance(nice, int) or not 0 <= nice <= 19:
        raise GraphConfigError(f"{where}: 'nice' must be an integer in 0..19, got {nice!r}")
    return NodeSpec(
        name=name,
        module=data["module"],
        parameters=_mapping(f"{where}.parameters", data.get("parameters")),
        respawn=bool(data.get("respawn", True)),
        env={k: str(v) for k, v in _mapping(f"{where}.env", data.get("env")).items()},
        args=tuple(str(a) for a in data.get("args") or ()),
        nice=nice,
        managed=bool(data.get("managed", False)),
        configure_after=_names(f"{where}.configure_after", data.get("configure_after")),
    )


def _names(where: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise GraphConfigError(f"{where}: expected a list of node names")
    return tuple(value)


def _check_configure_after(nodes: tuple[NodeSpec, ...]) -> None:
    """configure_after names managed nodes listed earlier (so the order has no cycle)."""
    earlier: set[str] = set()
    for node in nodes:
        for name in node.configure_after:
            if not node.managed:
                raise GraphConfigError(
                    f"node {node.name}: configure_after is for managed nodes only")
            if name not in earlier:
                raise GraphConfigError(
                    f"node {node.name}: configure_after {name!r} is not a managed node "
                    "listed before it")
        if node.managed:
            earlier.add(node.name)


def _record(data: Any) -> RecordConfig:
    data = _mapping("record", data)
    _check_keys("record", data,
                {"enable", "topics", "exclude", "output", "max_rate_hz", "compression"})
    topics = data.get("topics", "all")
    if topics == "all" or topics is None:
        topics = ()
    elif not isinstance(topics, list) or not all(isinstance(t, str) for t in topics):
        raise GraphConfigError("record.topics: expected 'all' or a list of topic names")
    defaults = RecordConfig()
    rates = _mapping("record.max_rate_hz", data.get("max_rate_hz"))
    if not all(isinstance(hz, int | float) and hz > 0 for hz in rates.values()):
        raise GraphConfigError("record.max_rate_hz: expected {topic: rate in Hz > 0}")
    compression = data.get("compression", defaults.compression)
    if compression not in ("zstd", "lz4", "none"):
        raise GraphConfigError("record.compression: expected zstd, lz4 or none")
    return RecordConfig(
        enable=bool(data.get("enable", False)),
        topics=tuple(topics),
        exclude=tuple(data.get("exclude", defaults.exclude)),
        output=Path(data.get("output", defaults.output)),
        max_rate_hz=tuple((str(t), float(hz)) for t, hz in rates.items()),
        compression=compression,
    )


def _flat(where: str, data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested mappings as dotted parameter names ({camera: {eye: ...}} -> camera.eye)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(_flat(where, value, f"{prefix}{key}."))
        elif value is None:
            raise GraphConfigError(f"{where}.{prefix}{key}: no value")
        else:
            out[f"{prefix}{key}"] = value
    return out


def _shared(data: Any, nodes: tuple[NodeSpec, ...]) -> dict[str, Any]:
    shared = _flat("shared", _mapping("shared", data))
    for node in nodes:
        own = set(_flat(f"{node.name}.parameters", node.parameters))
        if repeated := sorted(own & set(shared)):
            raise GraphConfigError(f"node {node.name!r} sets shared parameter(s) {repeated}: "
                                   "set them once under 'shared'")
    return shared


def parse_graph_config(data: Any) -> GraphConfig:
    """Build a :class:`GraphConfig` from the parsed YAML document."""
    data = _mapping("graph", data)
    _check_keys(
        "graph",
        data,
        {"nodes", "shared", "use_sim_time", "clock_publisher", "record", "restart",
         "ready_timeout_s", "configure_timeout_s", "stop_timeout_s", "log_root"},
    )
    raw_nodes = data.get("nodes")
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise GraphConfigError("graph: 'nodes' must be a non-empty list")
    nodes = tuple(_node(i, n) for i, n in enumerate(raw_nodes))
    names = [n.name for n in nodes]
    if duplicates := sorted({n for n in names if names.count(n) > 1}):
        raise GraphConfigError(f"graph: duplicate node names {duplicates}")
    _check_configure_after(nodes)
    restart_data = _mapping("restart", data.get("restart"))
    _check_keys("restart", restart_data, set(RestartPolicy.__dataclass_fields__))
    defaults = GraphConfig(nodes=nodes)
    clock_publisher = data.get("clock_publisher")
    if clock_publisher is not None and clock_publisher not in names:
        raise GraphConfigError(f"graph: clock_publisher {clock_publisher!r} is not a node name")
    return GraphConfig(
        nodes=nodes,
        shared=_shared(data.get("shared"), nodes),
        use_sim_time=bool(data.get("use_sim_time", False)),
        clock_publisher=clock_publisher,
        record=_record(data.get("record")),
        restart=RestartPolicy(**{k: float(v) for k, v in restart_data.items()}),
        ready_timeout_s=float(data.get("ready_timeout_s", defaults.ready_timeout_s)),
        configure_timeout_s=float(data.get("configure_timeout_s",
                                           defaults.configure_timeout_s)),
        stop_timeout_s=float(data.get("stop_timeout_s", defaults.stop_timeout_s)),
        log_root=Path(data.get("log_root", defaults.log_root)),
    )


def load_graph_config(path: Path | str) -> GraphConfig:
    """Read a graph YAML file (format: see ``config/graph.yaml``)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise GraphConfigError(f"cannot read {path}: {err.strerror}") from None
    except yaml.YAMLError as err:
        raise GraphConfigError(f"{path}: invalid YAML: {err}") from None
    return parse_graph_config(data)
