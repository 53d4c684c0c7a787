"""A hostile peer flooding one of the node's inputs loses it no other input's messages
(issue 31.1/31.2). Real processes: the node here (rclpy, DDS), a hostile peer and a wind
peer each a process of their own (tests/support/flood_peer.py), the winds counted from
the node's own recording, read back by the bag reader. No timing assertion: every wind
sent is asserted taken, with deadlines only as guards.

What was lost: the node's parameter services (rclpy's) held 1000 requests each, so a
peer's flood of 5 MB ListParameters requests piled up hundreds of MB in the node, and the
executor, working through them in order, fell seconds behind: wind/speed's subscription
(best effort, depth 50) lost its oldest winds meanwhile (89 of 225 in one case, the
first ones), and the simulation stalled; with the deep service queues, winds were also
lost one at a time in transport (1-4 of 225 in a case, even with the wind depth at
1000); and with the shared-memory port's default queue (512), a wind now and then
(fixed in bridge_sim/config/fastdds_localhost.xml). Figures: docs/hardening.md. A flood
on a topic the node does not read (to a reader in another process) lost none
(benchmarks/bench_peer_flood.py)."""
from __future__ import annotations

import selectors
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

PEER = Path(__file__).parent / 'support' / 'flood_peer.py'
N_WIND = 225  # 11 s at 20 Hz
BIG = 5_000_000  # bytes a request
BURST = 100  # requests sent before the node's executor takes any


def _peer(env, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(PEER), *map(str, args)], env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _line(proc, word: str, timeout: float = 180) -> str:
    """The peer's next line, which must start with ``word`` (a guard deadline)."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    assert sel.select(timeout), f'no {word!r} line from the peer in {timeout} s'
    line = proc.stdout.readline()
    assert line.startswith(word), (line, proc.stderr.read() if proc.poll() is not None
                                   else '')
    return line


def _stop(proc) -> str:
    """Its stdin closed (the peer's signal to stop), what it printed after."""
    try:
        return proc.communicate(timeout=60)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_a_flood_of_big_parameter_requests_loses_no_wind(domain_id, subprocess_env,
                                                         tmp_path, executor):
    """A hostile peer sends 100 ListParameters requests of 5 MB each to the node before
    its executor takes any, then floods on; meanwhile another peer sends 225 winds at 20
    Hz. The node takes every one of the 225 winds, in order (its recording holds them
    all), and keeps ticking."""
    from rclpy.parameter import Parameter

    from bridge_sim.ros.lifecycle import RosSession, make_executor
    from bridge_sim.ros.node import BridgeNode
    from msgs_adapter.mcap import read_messages

    bag = tmp_path / 'bag'
    ros = RosSession(signals=False, domain_id=domain_id).__enter__()
    node = BridgeNode(context=ros.context,
                      parameter_overrides=[Parameter('record_path', value=str(bag))])
    ros._executor = make_executor(ros.context, executor)  # the kind under test
    ros.add(node)
    hostile = _peer(subprocess_env, 'hostile', '/bridge_sim/list_parameters', BIG, BURST)
    wind = None
    try:
        _line(hostile, 'burst')  # the executor has taken nothing yet
        wind = _peer(subprocess_env, 'wind', N_WIND, 20.0, 'go')
        _line(wind, 'matched')  # the peer has matched the node's subscription
        wind_in = next(s for s in node.subscriptions if s.topic_name == '/wind/speed')
        deadline = time.monotonic() + 120
        while wind_in.get_publisher_count() < 1:  # and the node the peer's writer
            assert time.monotonic() < deadline, 'the node never matched the wind peer'
            ros.spin(timeout_s=0.05)
        wind.stdin.write('go\n')
        wind.stdin.flush()
        sent = []
        deadline = time.monotonic() + 300
        last = 10.0 + (N_WIND - 1) / 100
        ticks = node.ticks
        while time.monotonic() < deadline and not (sent and node.rt.wind == last):
            assert ros.spin(timeout_s=0.05) == 'timeout', 'the node stopped'
            if not sent and wind.poll() is None:
                sel = selectors.DefaultSelector()
                sel.register(wind.stdout, selectors.EVENT_READ)
                if sel.select(0):
                    sent.append(wind.stdout.readline())
            assert wind.poll() is None, wind.stderr.read()
        assert sent and sent[0].startswith(f'sent {N_WIND}'), sent
        assert node.rt.wind == last, f'the last wind never came: {node.rt.wind}'
        assert node.ticks > ticks, 'the simulation did not tick under the flood'
    finally:
        flood = _stop(hostile)
        if wind is not None:
            _stop(wind)
        node.close()
        ros.__exit__(None, None, None)
    n_flood = int(flood.split()[-1])
    assert n_flood > BURST, flood
    got = [round((struct.unpack_from('<d', m.data, 4)[0] - 10.0) * 100)
           for m in read_messages(bag, topics=['/wind/speed'])]
    lost = sorted(set(range(N_WIND)) - set(got))
    assert got == list(range(N_WIND)), f'{len(lost)} of {N_WIND} winds lost: {lost}'


@pytest.mark.parametrize('kind', ['bridge', 'monitor', 'wind'])
def test_the_bounded_parameter_services_answer_as_rclpys_did(ros_context, kind):
    """The node, the monitor and the wind publisher (and replay's node, made the same way)
    create rclpy's six parameter services themselves (with
    guard.SERVICE_DEPTH): a peer on another participant lists, gets, describes, types
    and sets parameters, singly and atomically, as `ros2 param` does; a value of the
    wrong type is refused with a reason."""
    from rcl_interfaces.msg import Parameter as ParamMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import (
        DescribeParameters,
        GetParameters,
        GetParameterTypes,
        ListParameters,
        SetParameters,
        SetParametersAtomically,
    )

    from support.ros import ParameterPeer

    def double(v):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)

    with ParameterPeer(ros_context, kind, timeout=30) as pp:
        node, param, value, call = pp.node, pp.param, pp.value, pp.call
        assert param in call(ListParameters, 'list_parameters',
                             ListParameters.Request()).result.names
        got = call(GetParameters, 'get_parameters', GetParameters.Request(names=[param]))
        assert got.values[0].type == ParameterType.PARAMETER_DOUBLE
        desc = call(DescribeParameters, 'describe_parameters',
                    DescribeParameters.Request(names=[param]))
        assert desc.descriptors[0].name == param
        types = call(GetParameterTypes, 'get_parameter_types',
                     GetParameterTypes.Request(names=[param]))
        assert list(types.types) == [ParameterType.PARAMETER_DOUBLE]
        text = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='fast')
        bad = call(SetParameters, 'set_parameters', SetParameters.Request(
            parameters=[ParamMsg(name=param, value=text)]))
        assert not bad.results[0].successful and bad.results[0].reason
        ok = call(SetParameters, 'set_parameters', SetParameters.Request(
            parameters=[ParamMsg(name=param, value=double(value))]))
        assert ok.results[0].successful, ok
        assert node.get_parameter(param).value == value
        atomic = call(SetParametersAtomically, 'set_parameters_atomically',
                      SetParametersAtomically.Request(
                          parameters=[ParamMsg(name=param, value=double(value + 1))]))
        assert atomic.result.successful, atomic
        assert node.get_parameter(param).value == value + 1
