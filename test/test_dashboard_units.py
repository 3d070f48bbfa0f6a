"""Pure pieces of the dashboards: parameter naming and typing, QoS matching, schemas, addresses."""
from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType, ParameterValue
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from af_hemo_ros.errors import CliError
from af_hemo_ros.recording.schema import service_definitions
from af_hemo_ros.ros.bridge import graph, parameters, ros_types
from af_hemo_ros.ros.web_address import check_bind_address, is_loopback, ws_url


def test_parameter_names_follow_foxglove_bridge():
    assert parameters.split_name('/virtual_patient.met') == ('/virtual_patient', 'met')
    assert parameters.split_name('/bed1/virtual_patient.qos_overrides./clock.depth') == (
        '/bed1/virtual_patient', 'qos_overrides./clock.depth')
    assert parameters.join_name('/bed1/virtual_patient', 'met') == '/bed1/virtual_patient.met'
    for bad in ('met', '/virtual_patient', '/virtual_patient.', 'virtual_patient.met', '/ns/.met'):
        with pytest.raises(ValueError):
            parameters.split_name(bad)


def test_client_values_take_the_declared_type():
    double = ParameterType.PARAMETER_DOUBLE
    assert parameters.to_ros('met', 4, double).value == 4.0
    assert isinstance(parameters.to_ros('met', 4, double).value, float)
    assert parameters.to_ros('seed', 3, ParameterType.PARAMETER_INTEGER).value == 3
    assert parameters.to_ros('flag', True, double).value is True        # the node refuses the type
    with pytest.raises(ValueError):
        parameters.to_ros('met', None, double)
    fg = parameters.to_foxglove('/vp.met', ParameterValue(type=double, double_value=1.0))
    assert fg.get_value() == 1.0 and fg.type is not None                # stays a float on the wire
    fg = parameters.to_foxglove('/vp.rhythm', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                             string_value='af'))
    assert fg.get_value() == 'af'


def test_subscription_qos_matches_the_publishers():
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert graph.subscription_qos([reliable]).reliability == ReliabilityPolicy.RELIABLE
    assert graph.subscription_qos([reliable, best_effort]).reliability == ReliabilityPolicy.BEST_EFFORT
    q = graph.subscription_qos([latched])
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL and q.depth == 1
    assert graph.subscription_qos([latched, reliable]).durability == DurabilityPolicy.VOLATILE
    assert graph.node_names([('virtual_patient', '/'), ('virtual_patient', '/bed1')]) == [
        '/bed1/virtual_patient', '/virtual_patient']
    assert not graph.served_service('/vp/get_parameters', 'rcl_interfaces/srv/GetParameters', '/br/')
    assert graph.served_service('/vp/reset', 'std_srvs/srv/Trigger', '/br/')


def test_stamps_and_schemas():
    for t in ('af_hemo_msgs/msg/HemodynamicState', 'af_hemo_msgs/msg/BeatMetrics',
              'rosgraph_msgs/msg/Clock', 'std_msgs/msg/Header', 'rcl_interfaces/msg/ParameterEvent'):
        assert ros_types.has_leading_stamp(t), t
    for t in ('std_msgs/msg/Float64', 'std_msgs/msg/String'):
        assert not ros_types.has_leading_stamp(t), t
    assert ros_types.normalise_message_type('std_msgs/Float64') == 'std_msgs/msg/Float64'
    with pytest.raises(ros_types.UnknownTypeError):
        ros_types.message_class('nope/msg/Missing')
    request, response = service_definitions('af_hemo_msgs/srv/SetHeartRate')
    assert request.name == 'af_hemo_msgs/srv/SetHeartRate_Request'
    assert b'bool hold' in request.data and b'---' not in request.data
    assert response.data.startswith(b'bool success\nstring message\n')
    assert service_definitions('std_srvs/srv/Trigger')[0].data == b''
    assert not ros_types.request_has_fields(ros_types.service_class('std_srvs/srv/Trigger'))


def test_addresses():
    assert is_loopback('127.0.0.1') and is_loopback('::1') and is_loopback('localhost')
    assert not is_loopback('0.0.0.0') and not is_loopback('192.168.1.5')
    assert ws_url('0.0.0.0', 8765) == 'ws://127.0.0.1:8765'
    assert ws_url('::1', 1) == 'ws://[::1]:1'
    with pytest.raises(CliError, match='65535'):
        check_bind_address('127.0.0.1', 70000)
    with pytest.raises(CliError, match='not a usable address'):
        check_bind_address('no-such-host.invalid', 8080)
