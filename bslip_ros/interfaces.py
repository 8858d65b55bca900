"""The walker's ROS contracts in one place: topic names, message types, frames (ROS-free).

Every node (simulator, controller, analyzer/recorder) and every test takes its topic names
from here, so a renamed topic is renamed everywhere. Names are relative (a namespace can
hold several walkers) except ``/clock`` (remapped to the walker's ``<ns>/clock``) and
``/diagnostics``. Types are the ``pkg/msg/Type`` strings of the
standard messages (rosbags spells them so; rclpy classes are looked up by the nodes).

The placement contract (docs/placement.md): when leg N takes off, the simulator publishes a
*swing request* on :func:`swing_topic` (nav_msgs/Odometry: the CoM state at takeoff, stamped
at that model time); a controller answers on :func:`placement_topic`
(geometry_msgs/Vector3Stamped, the same stamp): the unit leg direction CoM -> foot in the
frame its ``header.frame_id`` names, :data:`WORLD` or :data:`HEADING`.
"""

from __future__ import annotations

LEGS = (1, 2)

#: fixed frame of every message (REP 103: x forward, y left, z up)
WORLD = "world"
#: placement frame: x along the horizontal CoM velocity at touchdown, y left, z up
HEADING = "heading"
#: the frames a placement may name in ``header.frame_id``
PLACEMENT_FRAMES = (WORLD, HEADING)
#: odometry's child frame (world-aligned: identity orientation)
COM = "com"

#: longest accepted ``frame_id`` parameter (every message carries it)
MAX_FRAME_ID = 255
#: what :func:`frame_id_problem` accepts, in words
FRAME_ID_RULE = (f"a frame id: 1 to {MAX_FRAME_ID} printable ASCII characters, no whitespace, "
                 "not starting with '/'")


def frame_id_problem(frame: object) -> str | None:
    """Why ``frame`` cannot be a ``header.frame_id`` (:data:`FRAME_ID_RULE`; tf2 refuses a
    leading '/'), or None."""
    if not isinstance(frame, str) or not frame:
        return "is empty"
    if len(frame) > MAX_FRAME_ID:
        return f"has {len(frame)} characters"
    bad = next((c for c in frame if not (c.isascii() and c.isprintable()) or c.isspace()),
               None)
    if bad is not None:
        return f"contains {bad!r}"
    if frame.startswith("/"):
        return "starts with '/'"
    return None

ODOMETRY = "nav_msgs/msg/Odometry"
POSE = "geometry_msgs/msg/PoseStamped"
WRENCH = "geometry_msgs/msg/WrenchStamped"
POINT = "geometry_msgs/msg/PointStamped"
VECTOR = "geometry_msgs/msg/Vector3Stamped"
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

ODOM = "odom"
COM_POSE = "com_pose"
STRIDE = "stride"
MARKERS = "markers"
#: absolute, where aggregators listen; each status names its walker in ``hardware_id``
#: (bslip_ros.nodes.diagnostic_names)
DIAGNOSTICS = "/diagnostics"
#: absolute here; each walker's executables remap it to ``<namespace>/clock``
#: (-r /clock:=clock, bslip_ros.parameters.ros_args.with_walker_clock)
CLOCK = "/clock"


def wrench_topic(leg: int) -> str:
    """Force of leg ``leg`` on the CoM (WrenchStamped, N, world; zero in swing)."""
    return f"leg{leg}/wrench"


def touchdown_topic(leg: int) -> str:
    """Foot point at touchdown (PointStamped, stamped at the event)."""
    return f"leg{leg}/touchdown"


def takeoff_topic(leg: int) -> str:
    """Foot point at takeoff (PointStamped, stamped at the event)."""
    return f"leg{leg}/takeoff"


def swing_topic(leg: int) -> str:
    """Swing request of leg ``leg`` (Odometry at its takeoff), published by the simulator."""
    return f"leg{leg}/swing"


def placement_topic(leg: int) -> str:
    """Answer to a swing request (Vector3Stamped, same stamp), published by a controller."""
    return f"leg{leg}/placement"


#: Disturbances (docs/robustness.md, "In the simulator"). Input: a push to apply, Δv (m/s)
#: in the frame ``header.frame_id`` names (:data:`WORLD` or :data:`HEADING`), at the model
#: time of ``header.stamp`` (minus time_offset; a stamp not ahead of the walk: at once)
PUSH = "push"
#: input: the ground changes by ``point.z`` = Δh (m; < 0 a step down) for every touchdown
#: from the next one on (``point.x``, ``point.y`` must be 0)
GROUND_STEP = "ground_step"
#: output: each push applied, Δv (m/s) in the world frame, stamped at the instant
PUSH_APPLIED = "disturbance/push"
#: output: each touchdown on ground of another height than the stance foot's: the foot
#: point (m, world; z the new ground height), stamped at the touchdown
GROUND_STEP_APPLIED = "disturbance/ground_step"
#: the disturbance inputs the simulator subscribes to -> type
DISTURBANCE_INPUTS: dict[str, str] = {PUSH: VECTOR, GROUND_STEP: POINT}

#: topics the simulator publishes -> type
SIMULATOR_TOPICS: dict[str, str] = {
    ODOM: ODOMETRY,
    COM_POSE: POSE,
    **{wrench_topic(leg): WRENCH for leg in LEGS},
    **{touchdown_topic(leg): POINT for leg in LEGS},
    **{takeoff_topic(leg): POINT for leg in LEGS},
    **{swing_topic(leg): ODOMETRY for leg in LEGS},
    STRIDE: POSE,
    PUSH_APPLIED: VECTOR,
    GROUND_STEP_APPLIED: POINT,
    MARKERS: MARKERS_TYPE,
    DIAGNOSTICS: DIAGNOSTICS_TYPE,
    CLOCK: CLOCK_TYPE,
}

#: topics a controller publishes -> type
CONTROLLER_TOPICS: dict[str, str] = {placement_topic(leg): VECTOR for leg in LEGS}

#: every topic of a walker (what a recorder subscribes to) -> type
WALKER_TOPICS: dict[str, str] = {**SIMULATOR_TOPICS, **CONTROLLER_TOPICS}

#: the placement contract's topics (swing requests and placements): their writers are
#: TRANSIENT_LOCAL, so a subscriber that matches late (a recorder, a restarted controller)
#: still gets what was sent before (docs/placement.md "QoS"); every other topic is VOLATILE
TRANSIENT_LOCAL_TOPICS: frozenset[str] = frozenset(
    {*(swing_topic(leg) for leg in LEGS), *(placement_topic(leg) for leg in LEGS)})


def is_transient_local(name: str) -> bool:
    """Is the topic ``name`` (relative, absolute or in a namespace: ``/robot1/leg1/swing``)
    one of :data:`TRANSIENT_LOCAL_TOPICS`?"""
    return "/".join(name.strip("/").split("/")[-2:]) in TRANSIENT_LOCAL_TOPICS
