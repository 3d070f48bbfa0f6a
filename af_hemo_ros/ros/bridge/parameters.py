"""ROS parameters <-> Foxglove parameters, with foxglove_bridge's naming.

Foxglove names a ROS 2 parameter ``<fully qualified node name>.<parameter>``, e.g.
``/virtual_patient.met`` or ``/bed1/virtual_patient.resting_heart_rate_bpm``. Node names never
contain a dot, parameter names may (``qos_overrides./clock.depth``): the first dot separates.
"""
from __future__ import annotations

import foxglove
from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.msg import ParameterValue
from rclpy.parameter import Parameter as RosParameter
from rclpy.parameter import parameter_value_to_python


def join_name(node: str, parameter: str) -> str:
    return f'{node}.{parameter}'


def split_name(name: str) -> tuple[str, str]:
    """``/ns/node.param`` -> (``/ns/node``, ``param``); ValueError when it is not of that form."""
    node, dot, parameter = name.partition('.')
    if not dot or not parameter or not node.startswith('/') or node.endswith('/'):
        raise ValueError(f'parameter name {name!r} is not of the form /node.parameter')
    return node, parameter


def to_foxglove(name: str, value: ParameterValue) -> foxglove.Parameter:
    """A ROS ParameterValue as a Foxglove parameter (doubles keep their float type)."""
    native = parameter_value_to_python(value) if value.type != RosType.PARAMETER_NOT_SET else None
    if value.type == RosType.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(native), type=foxglove.ParameterType.Float64)
    if value.type == RosType.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in native],
                                  type=foxglove.ParameterType.Float64Array)
    if value.type == RosType.PARAMETER_BYTE_ARRAY:
        return foxglove.Parameter(name, value=bytes(b[0] if isinstance(b, bytes) else b for b in native))
    if isinstance(native, (list, tuple)) or hasattr(native, 'tolist'):
        native = list(native)
    return foxglove.Parameter(name, value=native)


def to_ros(parameter: str, value, ros_type: int | None) -> RosParameter:
    """A value sent by a client, as an rclpy Parameter of the node's declared type.

    Clients send whole numbers as integers (``met = 4``): for a double parameter they become
    floats. Anything else keeps its own type, so the node itself refuses a wrong one.
    """
    if ros_type == RosType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif (ros_type == RosType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list)
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        value = [float(v) for v in value]
    if value is None:
        raise ValueError('no value given')
    return RosParameter(parameter, value=value)
