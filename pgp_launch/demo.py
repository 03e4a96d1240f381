"""One demo episode: the whole graph fetches the hidden target once, as `make run` does.

``run_demo_episode(DemoSettings(...))`` starts the graph (config/graph.yaml with the scene
set to the settings' scenario and seed) in a fresh :class:`~pgp_launch.graph.Graph`, sends
the executor's Fetch goal, waits for the result and for /sim/ground_truth, stops the graph
and returns an :class:`EpisodeRecord`. scripts/run_demo.py (the demo) and
scripts/evaluate_demo.py (the closed-loop evaluation) both run episodes through it, so the
evaluation measures what the user runs.

Only evaluation code reads /sim/ground_truth: the record's ``success`` is the ground
truth's verdict, ``claimed_success`` the executor's.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pgp_interfaces.action import Fetch
from pgp_interfaces.msg import GroundTruth
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import String

from pgp_executor.summary_figure import StepPanel
from pgp_launch.config import GraphConfig, load_graph_config
from pgp_launch.graph import Graph
from pgp_ros.action_client import RaceFreeActionClient
from pgp_ros.client import RosClient, wait_for
from pgp_ros.images import image_to_numpy
from pgp_ros.time import to_duration

REPO = Path(__file__).resolve().parent.parent
DEFAULT_GRAPH = REPO / "config" / "graph.yaml"
EXECUTOR_MODULE = "pgp_executor.node"
REPLAN_MARK = "planning again"
# rclpy's console format: "[WARN] [1712345678.123456789] [pgp_executor]: message"
_ROS_LOG_PREFIX = re.compile(r"^\[[A-Z]+\] \[[0-9.]+\] \[[^\]]*\]: ")


@dataclass(frozen=True)
class DemoSettings:
    """What one episode runs; the defaults are `make run`'s."""

    graph: Path = DEFAULT_GRAPH
    scenario: str = "unknown_classes"
    seed: int = 0
    method: str = "pgp"
    simulations: int = 60
    max_steps: int = 8
    timeout_s: float = 600.0
    record: bool = True


@dataclass
class EpisodeRecord:
    """The outcome of one episode: the ground truth, the executor's claim, and costs."""

    settings: DemoSettings
    target_in_goal: bool
    object_fallen: bool
    claimed_success: bool
    steps: int
    wall_s: float
    error_code: int
    error_msg: str
    log_dir: Path
    planning_times_s: list[float] = field(default_factory=list)
    replans: list[str] = field(default_factory=list)
    bag_path: Path | None = None
    bag_bytes: int | None = None
    panels: list[StepPanel] = field(default_factory=list, repr=False)

    @property
    def success(self) -> bool:
        """The ground truth's verdict: the target in the goal region and nothing fell."""
        return self.target_in_goal and not self.object_fallen

    @property
    def false_claim(self) -> bool:
        """The executor claimed success that the ground truth denies (the worst outcome)."""
        return self.claimed_success and not self.success


class EpisodeError(RuntimeError):
    """The episode could not run (the graph came up without the executor's action)."""


def scenario_model(folder: str, scenario: str) -> str:
    """The shipped model folder of ``folder``'s method for ``scenario``
    (models/fetch/<method>_<unknown|known>), or "" when none is shipped for it (the
    method then answers MODEL_UNAVAILABLE rather than guide with the other scenario's
    networks)."""
    path = Path(folder)
    method = path.name.rsplit("_", 1)[0]
    suffix = "known" if scenario == "known_classes" else "unknown"
    candidate = path.with_name(f"{method}_{suffix}")
    root = Path(__file__).resolve().parent.parent
    return str(candidate) if (root / candidate).is_dir() or candidate.is_dir() else ""


def demo_graph(config: GraphConfig, scenario: str, seed: int) -> GraphConfig:
    """The graph with the shared scenario (every node's) set to ``scenario``, the
    planner's networks included, and sim_bridge's scene seed."""
    nodes = []
    for node in config.nodes:
        parameters = dict(node.parameters)
        for key, value in node.parameters.items():
            if key.startswith("model_") and value:
                parameters[key] = scenario_model(str(value), scenario)
        if node.name == "sim_bridge":
            parameters["seed"] = seed
        nodes.append(dataclasses.replace(node, parameters=parameters))
    return dataclasses.replace(config, nodes=tuple(nodes)).with_shared("scenario", scenario)


def episode_graph(settings: DemoSettings) -> GraphConfig:
    """The graph config one episode runs: the YAML, its scene, recording on or off."""
    config = demo_graph(load_graph_config(settings.graph), settings.scenario, settings.seed)
    return config if settings.record else config.with_record(False)


class Watcher:
    """Echoes the executor's steps and keeps the overlay image seen after each."""

    def __init__(self, client: RosClient, echo: Callable[[str], None] | None = None) -> None:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.overlay: Image | None = None
        self.truth: GroundTruth | None = None
        self.panels: list[StepPanel] = []
        self._echo = echo
        node = client.node
        node.create_subscription(Image, "/perception/overlay", self._overlay, 2)
        node.create_subscription(GroundTruth, "/sim/ground_truth", self._truth, latched)
        node.create_subscription(String, "/executor/steps", self._step, 10)

    def _overlay(self, msg: Image) -> None:
        self.overlay = msg

    def _truth(self, msg: GroundTruth) -> None:
        self.truth = msg

    def _step(self, msg: String) -> None:
        if self._echo is not None:
            self._echo(f"  {msg.data}")
        # "step N: KIND value V planned in ... P(target in goal) P"
        caption = msg.data.split(" value")[0]
        self.panel(caption, float(msg.data.rsplit(" ", 1)[-1]))

    def panel(self, caption: str, probability: float) -> None:
        if self.overlay is not None:
            self.panels.append(StepPanel(image_to_numpy(self.overlay), caption, probability))


def replan_reasons(log_path: Path) -> list[str]:
    """The executor's "planning again" warnings in its log file, ROS prefix removed."""
    if not log_path.is_file():
        return []
    reasons = []
    for line in log_path.read_text(errors="replace").splitlines():
        if REPLAN_MARK in line:
            reasons.append(_ROS_LOG_PREFIX.sub("", line.strip()))
    return reasons


def folder_bytes(path: Path | None) -> int | None:
    """Total size of the files under ``path`` (a bag folder), None when there is none."""
    if path is None or not path.exists():
        return None
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _executor_name(config: GraphConfig) -> str:
    for node in config.nodes:
        if node.module == EXECUTOR_MODULE:
            return node.name
    return "pgp_executor"


def run_demo_episode(
    settings: DemoSettings,
    echo: Callable[[str], None] | None = print,
    announce: Callable[[str], None] | None = None,
) -> EpisodeRecord:
    """Run the whole graph once for ``settings`` and return what happened.

    ``echo`` gets the demo's progress lines (the steps, the executor's states; None for
    none); ``announce`` the launcher's lines (None: the launcher's default, stderr). Wall
    time covers the whole episode, graph start and stop included. Raises EpisodeError
    when the executor's Fetch action never appears, AssertionError when a wait times out.
    """
    say = echo if echo is not None else (lambda _line: None)
    config = episode_graph(settings)
    graph_kwargs = {} if announce is None else {"announce": announce}
    planning: dict[int, float] = {}
    states: list[str] = []
    start = time.monotonic()
    graph = Graph(config, **graph_kwargs).start()
    try:
        # The demo's own node joins while the graph comes up, so discovery and the first
        # overlay are not waited for after it is ready (about 2 s of every episode).
        client = RosClient(graph.domain_id, name="pgp_demo")
        try:
            watcher = Watcher(client, echo)
            fetch = RaceFreeActionClient(client.node, Fetch, "/pgp_executor/fetch")
            graph.wait_ready()
            if not fetch.wait_for_server(timeout_sec=60.0):
                raise EpisodeError("the executor's Fetch action never appeared")
            wait_for(lambda: watcher.overlay is not None, 120.0, "perception's first overlay")
            watcher.panel("initial view", 0.0)
            say(f"fetching on {settings.scenario} seed {settings.seed} with "
                f"{settings.method}, {settings.simulations} simulations per step")
            goal = Fetch.Goal(method=settings.method, num_simulations=settings.simulations,
                              max_steps=settings.max_steps,
                              deadline=to_duration(settings.timeout_s))

            def feedback(msg) -> None:
                fb = msg.feedback
                if fb.step > 0:  # the feedback of an executed step carries its planning
                    planning[fb.step] = fb.planning_time
                if not states or states[-1] != fb.state:
                    states.append(fb.state)
                    say(f"[executor] {fb.state}")

            sent = fetch.send_goal_async(goal, feedback_callback=feedback)
            wait_for(sent.done, 30.0, "the Fetch goal to be accepted")
            done = sent.result().get_result_async()
            wait_for(done.done, settings.timeout_s + 60.0, "the episode to end")
            result = done.result().result
            wait_for(lambda: watcher.truth is not None, 10.0, "the evaluation's ground truth")
            truth = watcher.truth
        finally:
            client.close()
    finally:
        graph.stop()
    bag = graph.bag_path
    log_dir = graph.log_dir
    wall = time.monotonic() - start
    return EpisodeRecord(
        settings=settings,
        target_in_goal=bool(truth.target_in_goal),
        object_fallen=bool(truth.object_fallen),
        claimed_success=bool(result.success),
        steps=int(result.steps),
        wall_s=wall,
        error_code=int(result.error_code),
        error_msg=str(result.error_msg),
        log_dir=log_dir,
        planning_times_s=[planning[k] for k in sorted(planning)],
        replans=replan_reasons(log_dir / f"{_executor_name(config)}.log"),
        bag_path=bag,
        bag_bytes=folder_bytes(bag),
        panels=watcher.panels,
    )
