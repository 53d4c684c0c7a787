"""ROS 2 conventions, second step (issue 23), on real rclpy and DDS: live parameter types,
REP 145 accelerometers, remapped names in the in-process recording."""
from __future__ import annotations

import pytest

from support.ros import bridge_node, spin_until

pytestmark = pytest.mark.ros


def _set_over_service(ctx, ex, node_fqn: str, name: str, value):
    """What `ros2 param set NODE NAME VALUE` does: a SetParameters request over DDS with
    the value's own type (an integer stays INTEGER). Returns the SetParametersResult."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.node import Node

    cli_node = Node('param_cli', context=ctx)
    ex.add_node(cli_node)
    client = cli_node.create_client(SetParameters, f'{node_fqn}/set_parameters')
    assert spin_until(ex, client.service_is_ready, timeout=10)
    if isinstance(value, bool):
        pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, int):
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    elif isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                           value=pv)]))
    assert spin_until(ex, future.done, timeout=10)
    ex.remove_node(cli_node)
    cli_node.destroy_node()
    return future.result().results[0]


def test_live_integer_for_a_float_parameter_is_taken_as_that_float(ros_context):
    """Issue 23.3: `ros2 param set /bridge_sim real_time_factor 20` sends an INTEGER; it
    is taken as 20.0 (as at start), range checks still apply, a string is still refused
    and an integer parameter keeps its type."""
    from rclpy.parameter import Parameter

    node, ex = bridge_node(ros_context)
    try:
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 20)
        assert res.successful, res.reason
        assert node.rtf == 20.0
        p = node.get_parameter('real_time_factor')
        assert p.type_ == Parameter.Type.DOUBLE and p.value == 20.0
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'marker_exaggeration', 3)
        assert res.successful and node.out.marker_exaggeration == 3.0
        # still range-checked once converted: 0 is below 0.001
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 0)
        assert not res.successful and node.rtf == 20.0
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'real_time_factor', 'fast')
        assert not res.successful and 'type' in res.reason.lower()
        res = _set_over_service(ros_context, ex, '/bridge_sim', 'turbulence_seed', 7)
        assert res.successful
        assert node.get_parameter('turbulence_seed').type_ == Parameter.Type.INTEGER
    finally:
        node.close()
