"""What of the ROS graph the bridge serves, and with which QoS it listens (pure functions)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from af_hemo_ros.ros.qos import DATA_DEPTH

# Services answered through the Parameters capability (or internal to rclpy): not advertised.
HIDDEN_SERVICE_PACKAGES = ('rcl_interfaces/', 'type_description_interfaces/')


def served_service(name: str, type_name: str, own_prefix: str) -> bool:
    return not name.startswith(own_prefix) and not type_name.startswith(HIDDEN_SERVICE_PACKAGES)


def subscription_qos(publisher_qos: list) -> QoSProfile:
    """A QoS that matches every current publisher of a topic (like foxglove_bridge adapts).

    Reliable only when all publishers are reliable (a reliable reader does not match a
    best-effort writer); transient-local when all publishers latch (``~/info``), with their
    depth; otherwise the patient's data depth, so a burst after a stall is not cut short.
    """
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in publisher_qos)
    latched = bool(publisher_qos) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in publisher_qos)
    depth = max([q.depth for q in publisher_qos] + [1]) if latched else DATA_DEPTH
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def node_names(names_and_namespaces: list[tuple[str, str]]) -> list[str]:
    """Fully qualified node names from ``get_node_names_and_namespaces()``."""
    out = []
    for name, namespace in names_and_namespaces:
        out.append(('' if namespace == '/' else namespace.rstrip('/')) + '/' + name)
    return sorted(set(out))
