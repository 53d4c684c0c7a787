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
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import ListParameters, SetParameters, SetParametersAtomically

    from support.ros import ParameterPeer

    no_type = ParameterValue(type=99, double_value=1.0)
    flag = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True)
    with ParameterPeer(ros_context, kind) as pp:
        node, name, param, value, call, peer = (pp.node, pp.name, pp.param, pp.value,
                                                pp.call, pp.peer)
        guard = getattr(node, 'guard', None) or node._parameter_service.guard
        good = ParamMsg(name=param, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))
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
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'File "' not in err, err[-2000:]
    assert 'dropped what a peer sent (ValueError: 99 is not a valid' in err, err[-2000:]
