"""Who walked: the simulator's and the controller's self-descriptions, for the recorder.

Both are std_msgs/String JSON on RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1 topics (a recorder
that starts late still gets them), published at start-up and after every parameter change:

- ``bslip/walk_info`` (:data:`WALK_INFO_TOPIC`, the simulator): the schema
  :data:`bslip_ros.bags.walk_log.PROVENANCE_SCHEMA` without ``controller``: package
  version, walker, ``placement_source`` (``bo`` / ``wo`` / ``external``), ``lockstep``,
  ``noise_seed`` (None without motor noise) and ``simulator`` (its node name);
- ``bslip/controller_info`` (:data:`CONTROLLER_INFO_TOPIC`, each controller node):
  ``{"node": "/bslip_controller", "source": "module:Class", "parameters": {...}}``.

The recorder merges them (:func:`merge`) into the bag's provenance: metadata.yaml
``custom_data`` and the ``who_walked`` entry of ``/bslip/walker`` (docs/bags.md).
"""

from __future__ import annotations

import json
from collections.abc import Mapping

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

import bslip_ros
from bslip_ros.bags.walk_log import PROVENANCE_SCHEMA

WALK_INFO_TOPIC = "bslip/walk_info"
CONTROLLER_INFO_TOPIC = "bslip/controller_info"

#: the noise parameters whose non-zero value means motor noise is on
_NOISE_AMPLITUDES = ("noise_k", "noise_alpha_deg", "noise_beta_deg", "noise_l0")


def info_qos() -> QoSProfile:
    """RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1: the latest self-description."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def walk_info(node: Node, walker: Mapping, cfg: Mapping, noise: Mapping) -> dict:
    """The simulator's part of the provenance."""
    noisy = any(float(noise.get(k, 0.0)) != 0.0 for k in _NOISE_AMPLITUDES)
    return {"schema": PROVENANCE_SCHEMA, "package_version": bslip_ros.__version__,
            "walker": dict(walker), "placement_source": str(cfg["leg_placement"]),
            "lockstep": bool(cfg["lockstep"]),
            "noise_seed": int(noise["noise_seed"]) if noisy else None,
            "simulator": node.get_fully_qualified_name()}


def node_parameters(node: Node) -> dict:
    """Every parameter of ``node`` (name -> value), e.g. a controller's own."""
    names = node.list_parameters([], 0).names
    return {p.name: p.value for p in node.get_parameters(names) if p.name != "use_sim_time"}


def controller_info(node: Node, source: str) -> dict:
    return {"node": node.get_fully_qualified_name(), "source": source,
            "parameters": node_parameters(node)}


class InfoPublisher:
    """Publishes one self-description on ``topic`` (latched), when it changes."""

    def __init__(self, node: Node, topic: str) -> None:
        self._pub = node.create_publisher(String, topic, info_qos())
        self._last = ""

    def publish(self, info: Mapping) -> None:
        text = json.dumps(info, sort_keys=True, default=str)
        if text != self._last:
            self._last = text
            self._pub.publish(String(data=text))


def merge(walk: dict | None, controller: dict | None) -> dict | None:
    """The bag's provenance from the simulator's and the controller's descriptions (the
    controller counts only when the placements are external)."""
    if walk is None and controller is None:
        return None
    out = dict(walk or {"schema": PROVENANCE_SCHEMA, "placement_source": "external"})
    out["controller"] = controller if out.get("placement_source") == "external" else None
    return out
