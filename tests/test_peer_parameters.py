"""A peer's parameter requests that rclpy's own parameter services fail on (issue 31.1):
a ParameterValue of a type ROS does not have, and a parameter named '' (or a name with a
NUL, which arrives cut there). Real rclpy and DDS: the peer is another participant.

What was seen against a live `bridge-sim run`: type 99 in a set_parameters raised
ValueError out of rclpy's ``Parameter.from_parameter_msg``; rclpy's executor printed a
FATAL line with the traceback and the peer had no answer. A name '' was accepted and set
on a node that allows no undeclared parameters (rclpy declared it). rcl's own
~/get_type_description service logged a peer's malformed type hash raw, 100 kB a line."""
from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('kind', ['bridge', 'monitor', 'wind'])
def test_parameter_requests_rclpy_fails_on_are_refused_counted_and_answered(ros_context,
                                                                            capfd, kind):
    """Each request is answered: the bad parameter refused with its reason, a good one in
    the same SetParameters still set; nothing named '' appears; the failure is counted
    on the node's guard and warned about in one line, no traceback; a legitimate list
    afterwards is answered."""
    import rclpy
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import ListParameters, SetParameters, SetParametersAtomically
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from bridge_sim.physics.wind.profiles import constant
    from bridge_sim.ros.monitor import MonitorNode
    from bridge_sim.ros.node import BridgeNode
    from bridge_sim.ros.wind_publisher import WindPublisher
    from support.ros import spin_until

    if kind == 'bridge':
        node, name, param, value = (BridgeNode(context=ros_context), 'bridge_sim',
                                    'real_time_factor', 3.0)
    elif kind == 'monitor':
        node, name, param, value = (MonitorNode(context=ros_context), 'bridge_monitor',
                                    'window_s', 900.0)
    else:
        wind = WindPublisher(constant(20.0), 10.0, context=ros_context, quiet=True)
        wind.node.declare_parameter('probe', 1.0)
        node, name, param, value = wind.node, 'bridge_wind', 'probe', 2.0
    guard = getattr(node, 'guard', None) or node._parameter_service.guard
    peer_ctx = Context()
    rclpy.init(context=peer_ctx, domain_id=ros_context.get_domain_id())
    peer = rclpy.create_node('param_peer', context=peer_ctx)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    pex = SingleThreadedExecutor(context=peer_ctx)
    pex.add_node(peer)

    def call(srv, suffix, request):
        client = peer.create_client(srv, f'/{name}/{suffix}')
        assert spin_until(ex, lambda: pex.spin_once(timeout_sec=0.01) or
                          client.service_is_ready(), timeout=60), suffix
        fut = client.call_async(request)
        assert spin_until(ex, lambda: pex.spin_once(timeout_sec=0.01) or fut.done(),
                          timeout=60), f'no answer from {suffix}'
        return fut.result()

    no_type = ParameterValue(type=99, double_value=1.0)
    good = ParamMsg(name=param, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=value))
    flag = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
    try:
        res = call(SetParameters, 'set_parameters', SetParameters.Request(
            parameters=[ParamMsg(name=param, value=no_type), good]))
        assert [r.successful for r in res.results] == [False, True], res
        assert '99' in res.results[0].reason
        assert node.get_parameter(param).value == value
        res = call(SetParametersAtomically, 'set_parameters_atomically',
                   SetParametersAtomically.Request(
                       parameters=[good, ParamMsg(name=param, value=no_type)]))
        assert not res.result.successful and '99' in res.result.reason, res
        for bad in ('', '\x00\x1b[2J'):
            res = call(SetParameters, 'set_parameters', SetParameters.Request(
                parameters=[ParamMsg(name=bad, value=flag)]))
            assert not res.results[0].successful and 'empty' in res.results[0].reason
            res = call(SetParametersAtomically, 'set_parameters_atomically',
                       SetParametersAtomically.Request(
                           parameters=[ParamMsg(name=bad, value=flag)]))
            assert not res.result.successful and 'empty' in res.result.reason
        names = call(ListParameters, 'list_parameters', ListParameters.Request())
        assert param in names.result.names and '' not in names.result.names
        assert not node.has_parameter('')
        assert guard.total >= 6, guard.counts
        # rcl's ~/get_type_description logged a peer's malformed hash raw (100 kB a line,
        # unlimited): off on our nodes (guard.no_type_description); the parameter
        # services, announced with it, are there
        services = dict(peer.get_service_names_and_types())
        assert f'/{name}/list_parameters' in services
        assert f'/{name}/get_type_description' not in services, sorted(services)
    finally:
        peer.destroy_node()
        rclpy.try_shutdown(context=peer_ctx)
        if hasattr(node, 'close'):
            node.close()
        node.destroy_node()
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'File "' not in err, err[-2000:]
    assert 'dropped what a peer sent (ValueError: 99 is not a valid' in err, err[-2000:]
