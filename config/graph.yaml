# The full pgp-fetch node graph (the demo), started by
# `python scripts/launch_graph.py config/graph.yaml`; config/sim_bridge.yaml is the robot alone.
#
# nodes: one process each, `python -m <module> [args] --ros-args -r __node:=<name>
#   --params-file <log dir>/params/<name>.yaml`.
#   name        the ROS node name (the launcher remaps the node to it and waits for it)
#   module      the Python module run with -m
#   parameters  written as {name: {ros__parameters: {...}}} (optional)
#   respawn     restart the node when it dies, with backoff (default true)
#   managed     a lifecycle node the launcher configures and activates (default false),
#               after each restart too; a failed configure stops the launch with its reason
#   configure_after  managed nodes listed earlier that must be active before this managed
#               node is configured (default none: all come up in parallel)
#   env, args   extra environment variables / arguments before --ros-args (optional)
#   nice        scheduling niceness 0-19 (default 0): the nodes off the planning path
#               yield the CPU to the planner (and sim_bridge's real-time loop) on 2 cores
# use_sim_time is given to every node except clock_publisher (and the recorder).
# record: a bag of the run in <output>/<run id>/ (mcap, rosbag2 metadata version 9);
#   topics: all, or a list; exclude: topics left out of "all";
#   max_rate_hz: {topic: Hz} caps (the recording profile; a frame's colour, depth and
#   camera_info share a cap, so they stay together); compression: zstd, lz4 or none.
# Restart backoff, ready/stop time limits and the log folder (logs/<run id>/<node>.log)
# have defaults: see pgp_launch/config.py.

# shared: graph-wide facts, given to every node as parameters (nested keys become dotted
#   names: camera.eye); a node entry may not set one itself. `make run --scenario` sets
#   scenario here. camera: the scene camera's pose and field of view (pgp_world
#   CameraConfig; sim_bridge renders with it, perception and belief read images with it).

shared:
  scenario: unknown_classes
  camera:
    eye: [0.2, 0.0, 0.67]
    target: [1.0, 0.0, 0.67]
    up: [0.0, 0.0, 1.0]
    fov_deg: 87.0

use_sim_time: true
clock_publisher: sim_bridge
ready_timeout_s: 60.0

nodes:
  - name: sim_bridge
    module: sim_bridge.node
    parameters:
      seed: 0
      # 2 Hz, not 5: each 320x240 frame costs ~35 ms of render plus its publication and
      # every subscriber's wake-up (sim_bridge took half a core at 5 Hz, py-spy); the
      # perception node reads 1 Hz and the bag records 1 Hz of it
      camera_rate_hz: 2.0
      # /clock and joint states at 25 Hz, not 100 / 50: every message wakes each
      # subscriber's Python executor, and at those rates the idle graph took 1.6 of the
      # 2 cores (scripts/benchmark_idle_graph.py; the planner's search gets what is left)
      clock_rate_hz: 25.0
      joint_state_rate_hz: 25.0
      image_width: 320
      image_height: 240
      # The goal table's camera (/goal_camera/*): the executor claims success only when it
      # sees the target there after a goal PLACE. 64x64 at 1 Hz costs ~2.5 ms of render a
      # second (docs/goal_camera.md); the executor waits for the next frame after a PLACE.
      goal_camera_enable: true
      goal_camera_rate_hz: 1.0
      goal_camera_size: 64
      real_time_factor: 1.0
  - name: pgp_perception
    module: pgp_perception.node
    managed: true
    nice: 10
    env: {OMP_NUM_THREADS: "1"}
    parameters:
      max_rate_hz: 1.0
  - name: pgp_belief
    module: pgp_belief.node
    nice: 5
    env: {OMP_NUM_THREADS: "1"}
  - name: pgp_planner
    module: pgp_planner.node
    managed: true
    # Perception is what the first step waits on: it loads in ~4 s alone but took ~13 s
    # beside the planner's three processes loading torch and PyBullet (the planner had
    # 5 s to spare). Configured after it, the planner loads while the first view is
    # perceived and believed.
    configure_after: [pgp_perception]
    env: {OMP_NUM_THREADS: "1"}
    parameters:
      use_sim_time: false  # its deadlines are wall time; /clock would only wake it
      model_pgp: models/fetch/pgp_unknown
      model_sf_pgp: models/fetch/sf_pgp_unknown
      model_igp: models/fetch/igp_unknown
      # Guided leaves valued half by V~, half by a random rollout (AlphaGo's mix): alone,
      # V~ put a held box at -2 and the demo probed blindly for the hidden target until
      # the horizon (docs/demo_evaluation.md, round 4)
      rollout_mix: 0.5
      # Each search on 2 warm root-parallel worker processes (parallel_service): a
      # 100-simulation PGP call 3.3 -> 1.4 s on the idle 2-core machine (docs/fetch.md)
      workers: 2
  - name: pgp_executor
    module: pgp_executor.node
    nice: 5
    parameters:
      num_simulations: 60
      goal_camera_timeout_s: 10.0

record:
  enable: true
  topics: all
  exclude: [/parameter_events, /rosout]
  output: runs/bags
  compression: zstd
  # The camera at 1 Hz in the bag (5 Hz live), joint states at 5 Hz (25 live); /clock,
  # the perception overlay, detections, beliefs and every executed step are kept whole.
  max_rate_hz:
    /camera/color/image_raw: 1.0
    /camera/depth/image_raw: 1.0
    /camera/camera_info: 1.0
    /joint_states: 5.0
