"""The graph YAML: parsing, validation errors that name the key, derived parameters."""

from __future__ import annotations

from pathlib import Path

import pytest

from pgp_launch.config import (
    RECORDER_NODE,
    GraphConfigError,
    RestartPolicy,
    load_graph_config,
    parse_graph_config,
)
from pgp_launch.demo import demo_graph

REPO = Path(__file__).resolve().parents[2]


def test_sim_bridge_graph_starts_sim_bridge_and_records() -> None:
    config = load_graph_config(REPO / "config" / "sim_bridge.yaml")
    (sim,) = config.nodes
    assert (sim.name, sim.module, sim.respawn) == ("sim_bridge", "sim_bridge.node", True)
    assert config.node_parameters(sim)["scenario"] == "known_classes"
    assert sim.parameters["image_width"] == 320 and sim.parameters["real_time_factor"] == 1.0
    assert config.record.enable and config.record.topics == ()
    # sim_bridge publishes /clock, so it alone runs on wall time.
    assert "use_sim_time" not in config.node_parameters(sim)


def test_the_demo_records_a_profile_with_compressed_chunks() -> None:
    """The demo's recording profile reaches the recorder's command line."""
    config = load_graph_config(REPO / "config" / "graph.yaml")
    assert config.record.enable and config.record.compression == "zstd"
    rates = dict(config.record.max_rate_hz)
    assert rates["/camera/color/image_raw"] == rates["/camera/depth/image_raw"] == 1.0
    args = config.recorder_spec(Path("/tmp/x")).args
    caps = args[args.index("--max-rate") + 1:args.index("--compression")]
    assert "/camera/color/image_raw:1" in caps and "/camera/camera_info:1" in caps
    assert args[args.index("--compression") + 1] == "zstd"
    assert "/clock" not in rates  # replays keep the simulation's own time whole


def test_use_sim_time_goes_to_every_node_but_the_clock_publisher() -> None:
    config = parse_graph_config({
        "use_sim_time": True,
        "clock_publisher": "sim",
        "nodes": [{"name": "sim", "module": "a"}, {"name": "belief", "module": "b",
                                                    "parameters": {"k": 3}}],
    })
    sim, belief = config.nodes
    assert config.node_parameters(belief) == {"use_sim_time": True, "k": 3}
    assert config.node_parameters(sim) == {}
    recorder = config.recorder_spec(Path("/tmp/x"))
    assert recorder.name == RECORDER_NODE and not recorder.respawn
    assert config.node_parameters(recorder) == {}
    assert recorder.args[:2] == ("--output", "/tmp/x")


@pytest.mark.parametrize(
    ("document", "fragment"),
    [
        ({"nodes": []}, "'nodes' must be a non-empty list"),
        ({"nodes": [{"name": "a"}]}, "nodes[0]: 'module'"),
        ({"nodes": [{"name": "a", "module": "m", "respwan": True}]}, "unknown key(s) ['respwan']"),
        ({"nodes": [{"name": "a b", "module": "m"}]}, "not a valid ROS node name"),
        ({"nodes": [{"name": "a", "module": "m"}] * 2}, "duplicate node names ['a']"),
        ({"nodes": [{"name": "a", "module": "m"}], "clock_publisher": "z"}, "clock_publisher"),
        ({"nodes": [{"name": "a", "module": "m"}], "record": {"topics": 3}}, "record.topics"),
        ({"nodes": [{"name": "a", "module": "m"}], "restart": {"delay": 1}}, "restart"),
        ({"nodes": [{"name": "a", "module": "m"}], "record": {"max_rate_hz": {"/c": 0}}},
         "record.max_rate_hz"),
        ({"nodes": [{"name": "a", "module": "m"}], "record": {"compression": "gzip"}},
         "record.compression"),
        ({"nodes": [{"name": "a", "module": "m", "nice": 25}]}, "'nice' must be an integer"),
        ({"nodes": [{"name": "a", "module": "m", "nice": "low"}]}, "'nice' must be an integer"),
        ({"nodes": [{"name": "a", "module": "m", "configure_after": "b"}]},
         "configure_after: expected a list"),
        ({"nodes": [{"name": "a", "module": "m", "managed": True},
                    {"name": "b", "module": "m", "configure_after": ["a"]}]},
         "for managed nodes only"),
        ({"nodes": [{"name": "a", "module": "m", "managed": True, "configure_after": ["b"]},
                    {"name": "b", "module": "m", "managed": True}]},
         "not a managed node listed before it"),
        ({"nodes": [{"name": "a", "module": "m"},
                    {"name": "b", "module": "m", "managed": True, "configure_after": ["a"]}]},
         "not a managed node listed before it"),
    ],
)
def test_malformed_graphs_name_the_fault(document: dict, fragment: str) -> None:
    with pytest.raises(GraphConfigError) as err:
        parse_graph_config(document)
    assert fragment in str(err.value)


def test_unreadable_yaml_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text("nodes: [\n")
    with pytest.raises(GraphConfigError, match="invalid YAML"):
        load_graph_config(path)
    with pytest.raises(GraphConfigError, match="cannot read"):
        load_graph_config(tmp_path / "missing.yaml")


def test_parameter_override_and_unknown_node() -> None:
    config = parse_graph_config({"nodes": [{"name": "a", "module": "m", "parameters": {"x": 1}}]})
    assert config.with_parameter("a", "y", 2).nodes[0].parameters == {"x": 1, "y": 2}
    with pytest.raises(GraphConfigError, match="no node named 'b'"):
        config.with_parameter("b", "y", 2)


def test_backoff_doubles_from_a_tenth_of_a_second_up_to_the_cap() -> None:
    policy = RestartPolicy()
    assert [policy.delay(n) for n in range(1, 9)] == pytest.approx(
        [0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4, 8.0])


def test_the_demo_graph_runs_the_robot_side_on_simulated_time() -> None:
    """Every node that stamps or compares times of the robot runs on /clock; the
    planner, whose deadlines are wall time, does not subscribe to it."""
    config = load_graph_config(REPO / "config" / "graph.yaml")
    names = [n.name for n in config.nodes]
    assert names == ["sim_bridge", "pgp_perception", "pgp_belief", "pgp_planner", "pgp_executor"]
    assert all(n.respawn for n in config.nodes)
    sim_time = {n.name: config.node_parameters(n).get("use_sim_time") for n in config.nodes}
    assert sim_time == {"sim_bridge": None, "pgp_perception": True, "pgp_belief": True,
                        "pgp_planner": False, "pgp_executor": True}
    # The planner and sim_bridge's real-time loop keep priority; the others yield.
    nice = {n.name: n.nice for n in config.nodes}
    assert nice["pgp_planner"] == nice["sim_bridge"] == 0
    assert min(nice["pgp_perception"], nice["pgp_belief"], nice["pgp_executor"]) > 0
    # The torch users run one OpenMP thread: two spinning threads per process on 2 shared
    # cores made the planner's network passes (and its first search) 3x slower.
    for node in config.nodes:
        if node.name in ("pgp_perception", "pgp_belief", "pgp_planner"):
            assert node.env.get("OMP_NUM_THREADS") == "1", node.name


def test_a_known_class_demo_runs_the_known_class_model_in_every_node() -> None:
    """Every node gets the shared scenario (the belief node had unknown_classes fixed),
    and the planner the networks shipped for it."""
    config = demo_graph(load_graph_config(REPO / "config" / "graph.yaml"), "known_classes", 3)
    for node in config.nodes:
        assert config.node_parameters(node)["scenario"] == "known_classes", node.name
        assert "scenario" not in node.parameters, node.name  # one source: shared
    assert config.node_parameters(config.recorder_spec(Path("/tmp/x"))) == {}
    nodes = {n.name: n.parameters for n in config.nodes}
    planner = nodes["pgp_planner"]
    assert planner["model_pgp"] == "models/fetch/pgp_known"
    assert planner["model_sf_pgp"] == planner["model_igp"] == ""  # none shipped: refused
    unknown = demo_graph(load_graph_config(REPO / "config" / "graph.yaml"), "unknown_classes", 0)
    assert {n.name: n.parameters for n in unknown.nodes}["pgp_planner"]["model_igp"] == \
        "models/fetch/igp_unknown"


def test_shared_facts_reach_every_node_under_dotted_names() -> None:
    config = parse_graph_config({
        "shared": {"scenario": "known_classes", "camera": {"eye": [0.1, 0.0, 0.6]}},
        "nodes": [{"name": "a", "module": "m", "parameters": {"x": 1}},
                  {"name": "b", "module": "m"}]})
    assert config.shared == {"scenario": "known_classes", "camera.eye": [0.1, 0.0, 0.6]}
    for node in config.nodes:
        assert config.node_parameters(node)["camera.eye"] == [0.1, 0.0, 0.6]
    assert config.with_shared("scenario", "unknown_classes").node_parameters(
        config.nodes[0]) == {"scenario": "unknown_classes", "camera.eye": [0.1, 0.0, 0.6],
                             "x": 1}


@pytest.mark.parametrize("parameters", [{"scenario": "x"}, {"camera": {"eye": [0, 0, 0]}},
                                        {"camera.eye": [0, 0, 0]}])
def test_a_node_may_not_set_a_shared_fact(parameters) -> None:
    with pytest.raises(GraphConfigError, match=r"node 'a' sets shared parameter"):
        parse_graph_config({"shared": {"scenario": "k", "camera": {"eye": [1, 2, 3]}},
                            "nodes": [{"name": "a", "module": "m", "parameters": parameters}]})
