"""The parameters of every bslip node and executable, declared once (ROS-free).

Groups: the walker (:mod:`bslip_ros.parameters.walker`), the simulator, the controller (the walker
only), the analyzer and the heartbeat. :data:`NODES` maps each node name to its parameters;
:data:`EXECUTABLES` maps each executable to the nodes it runs. The ROS adapter
(:func:`bslip_ros.nodes.parameters.declare_node_parameters`) declares exactly these.
"""

from __future__ import annotations

from bslip_ros.interfaces import WALKER_TOPICS
from bslip_ros.parameters.params import Param
from bslip_ros.parameters.walker import WALKER_PARAMS

SIMULATOR_PARAMS: tuple[Param, ...] = (
    Param("leg_placement", "bo", "who answers the swing requests: bo / wo (the kernel's "
          "policies, in-process) or external (a controller on leg1/placement, "
          "leg2/placement; docs/placement.md)", choices=("bo", "wo", "external")),
    Param("lockstep", True, "external: wait for the placement stamped with each swing "
          "request (deterministic: the offline stride map); false: use the latest "
          "placement of that leg"),
    Param("command_timeout", 1.0, "wall time to wait for a placement before reporting it "
          "(the simulator then holds and keeps waiting)", low=0.001, high=3600.0, unit="s"),
    Param("placement_deadline", 0.0, "wall time a placement hold may last before the walk "
          "ends as failed (exit status 3 with shutdown_on_done, the reason names the request);"
          " 0 = automatic: 10 s when the run is bounded (max_strides > 0 with "
          "shutdown_on_done, e.g. bslip-bringup --strides N), never otherwise",
          low=0.0, high=1e6, unit="s"),
    Param("publish_rate", 500.0, "state publishing rate (of model time)",
          low=1.0, high=10000.0, unit="Hz"),
    Param("real_time_factor", 1.0, "model seconds per wall second; 0 = as fast as "
          "possible (use sim time: /clock)", low=0.0, high=1000.0),
    Param("publish_clock", True, "publish model time on /clock"),
    Param("max_strides", 0, "stop stepping after this many strides (0 = unlimited)",
          low=0, high=1_000_000_000),
    Param("shutdown_on_done", False, "exit the process once max_strides are done (or the "
          "walk failed: exit status 3)"),
    Param("start", "periodic", "start state: periodic (the core's periodic solution for "
          "the configured walker, BO) or xc (start_xc)", choices=("periodic", "xc")),
    Param("start_xc", (0.93, 0.44, 1.26, 0.95, 0.11), "x_c = [z (m), zdot (m/s), |v| "
          "(m/s), l1 (m), zeta (rad)] at the start section (start: xc)", length=5),
    Param("start_heading_deg", 0.0, "velocity heading at the start section",
          low=-360.0, high=360.0, unit="deg"),
    Param("time_offset", 0.0, "added to model time in every header.stamp; at run time it "
          "may only grow (stamps never move backwards)", low=0.0, high=1.0e9, unit="s"),
    Param("frame_id", "world", "fixed frame of every message", frame=True),
    Param("markers_rate", 30.0, "marker rate (of model time); 0 = no markers",
          low=0.0, high=1000.0, unit="Hz"),
    Param("trail_length", 400, "CoM trail points in the markers", low=0, high=100000),
    Param("qos_depth", 5000, "KEEP_LAST depth of the streaming topics (reliable)",
          low=1, high=100000, read_only=True),
    Param("wait_for_subscribers", 0, "before the first sample (and after ~/reset), wait "
          "until odom has this many subscribers (0 = start at once)", low=0, high=1000),
    Param("wait_for_all_topics", False, "before the first sample (and after ~/reset), "
          "also wait until every topic of this node has a subscriber (a recorder)"),
    Param("free_run_batch", 20, "real_time_factor 0: samples published per executor "
          "turn", low=1, high=100000),
    Param("diagnostics_period", 1.0, "wall time between periodic diagnostics",
          low=0.05, high=3600.0, unit="s"),
    Param("disturbances", "", "pushes and ground steps of the walk as JSON (schema "
          "bslip_disturbances/1: pushes, ground; docs/robustness.md); '' = none. Applied "
          "from the start; a change takes effect at the next ~/reset"),
    Param("managed", False, "start as a lifecycle node (unconfigured): configure builds, "
          "checks and solves the walker, activate walks, deactivate pauses, cleanup resets "
          "(docs/nodes.md 'Managed nodes')", read_only=True),
)

#: the simulator's motor noise (bslip_ros.analysis.noise, docs/veer.md): per-step leg parameter
#: perturbations drawn at each swing start; with the same seed the node walks the same path as
#: the ``bslip veer`` walker whose "seed" it is
NOISE_PARAMS: tuple[Param, ...] = (
    Param("noise_k", 0.0, "motor noise: standard deviation of each leg's stiffness per step "
          "(0 = none)", low=0.0, high=1e6, unit="N/m", read_only=True),
    Param("noise_alpha_deg", 0.0, "motor noise: standard deviation of each leg's angle of "
          "attack per step", low=0.0, high=30.0, unit="deg", read_only=True),
    Param("noise_beta_deg", 0.0, "motor noise: standard deviation of each leg's azimuth per "
          "step", low=0.0, high=30.0, unit="deg", read_only=True),
    Param("noise_l0", 0.0, "motor noise: standard deviation of each leg's rest length per "
          "step", low=0.0, high=0.5, unit="m", read_only=True),
    Param("noise_kind", "white", "motor noise process: white, ar1 (noise_corr_length) or fgn "
          "(noise_hurst)", choices=("white", "ar1", "fgn"), read_only=True),
    Param("noise_corr_length", 10.0, "AR(1) correlation length", low=0.01, high=1e6,
          unit="strides", read_only=True),
    Param("noise_hurst", 0.8, "Hurst exponent of the fractional Gaussian noise", low=0.01,
          high=0.99, read_only=True),
    Param("noise_seed", 0, "seed of the noise (a bslip veer walk's 'seed' reproduces that "
          "walk)", low=0, high=2**63 - 1, read_only=True),
)

#: the topics the analyzer records by default: every simulator and controller topic
#: (relative names) and /clock (bslip_ros.interfaces.WALKER_TOPICS)
DEFAULT_TOPICS = tuple(WALKER_TOPICS)

#: the controller's own parameters (besides the walker)
CONTROLLER_PARAMS: tuple[Param, ...] = (
    Param("qos_depth", 5000, "KEEP_LAST depth of leg{N}/swing and leg{N}/placement "
          "(reliable)", low=1, high=100000, read_only=True),
)

ANALYZER_PARAMS: tuple[Param, ...] = (
    Param("record", True, "record from start-up (else wait for ~/start_recording)"),
    Param("output_dir", "bags", "directory that receives one bag directory per recording"),
    Param("bag_name", "", "name of the next bag directory ('' = UTC start time "
          "YYYY-MM-DDTHH-MM-SS); one plain name of letters, digits and '_-.:', at most 128 "
          "characters, no '/' or '..'; _1, _2 .. added if taken"),
    Param("clock_best_effort", False, "record /clock BEST_EFFORT (for a best-effort "
          "/clock publisher; then /clock is outside the zero-loss guarantee)",
          read_only=True),
    Param("qos_depth", 5000, "KEEP_LAST depth of the recording subscriptions",
          low=1, high=100000, read_only=True),
    Param("chunk_bytes", 131072, "close an MCAP chunk at this size",
          low=4096, high=1 << 24, unit="bytes"),
    Param("chunk_seconds", 0.25, "close an MCAP chunk this long (wall) after its first "
          "message: at most this much data is at risk on kill -9", low=0.01, high=10.0,
          unit="s"),
    Param("radius_window", 10, "number N of last strides averaged by ~/walking_radius",
          low=1, high=100000),
    Param("executor", "single", "executor: single (SingleThreadedExecutor + draining "
          "callbacks; lossless, docs/nodes.md) or events (rclpy.experimental.EventsExecutor)",
          choices=("single", "events"), read_only=True),
    Param("topics", DEFAULT_TOPICS, "recorded topics: walker topic names (relative to the "
          "namespace) or 'name:pkg/msg/Type'", read_only=True),
    Param("extra_topics", ("",), "more topics recorded besides 'topics' (e.g. a "
          "controller's debug topic 'ctrl/error:std_msgs/msg/Float64'); '' entries are "
          "ignored, a topic already in 'topics' is recorded once", read_only=True),
    Param("managed", False, "start the recorder as a lifecycle node (unconfigured): "
          "configure subscribes, activate records (a new bag), deactivate closes the bag, "
          "cleanup resets (docs/nodes.md 'Managed nodes')", read_only=True),
)

HEARTBEAT_PARAMS: tuple[Param, ...] = (
    Param("rate", 10.0, "publishing rate; changeable at run time", low=0.1, high=1000.0,
          unit="Hz"),
    Param("frame_id", "world", "header.frame_id of every message", frame=True),
)

#: parameters every rclpy node has (declared by rclpy itself, never unknown)
ROS_BUILTIN = (Param("use_sim_time", False, "take the time from /clock (rclpy's own)"),
               Param("start_type_description_service", True, "offer the type description "
                     "service (rclpy's own; in every `ros2 param dump`)"))

#: node name -> (group title, its parameters) in declaration order
NODES: dict[str, tuple[tuple[str, tuple[Param, ...]], ...]] = {
    "bslip_simulator": (("walker", WALKER_PARAMS), ("simulator", SIMULATOR_PARAMS),
                        ("noise", NOISE_PARAMS)),
    "bslip_controller": (("walker", WALKER_PARAMS), ("controller", CONTROLLER_PARAMS)),
    "bslip_analyzer": (("walker", WALKER_PARAMS), ("analyzer", ANALYZER_PARAMS)),
    "bslip_heartbeat": (("heartbeat", HEARTBEAT_PARAMS),),
}

#: executable (console script) -> the nodes it runs
EXECUTABLES: dict[str, tuple[str, ...]] = {
    "bslip-simulator": ("bslip_simulator",),
    "bslip-controller": ("bslip_controller",),
    "bslip-analyzer": ("bslip_analyzer",),
    "bslip-heartbeat": ("bslip_heartbeat",),
    "bslip-bringup": ("bslip_simulator", "bslip_controller", "bslip_analyzer"),
}


def node_params(node: str) -> tuple[Param, ...]:
    """All parameters of ``node`` (KeyError for a node we do not have)."""
    return tuple(p for _title, group in NODES[node] for p in group)


def known_names(node: str) -> set[str]:
    """Every parameter name ``node`` accepts (its own and rclpy's built-in ones)."""
    return {p.name for p in node_params(node)} | {p.name for p in ROS_BUILTIN}
