"""The executor of every bridge_sim ROS process (issue 29.1): rclpy's EventsExecutor where
rclpy has it, SingleThreadedExecutor on request or where it does not; the session's
shutdown contract on both (a signal shuts the context down from another thread: spin
returns 'signal', nothing raises, ros2/ros2cli#854)."""
import sys
import threading

import pytest

from support.ros import wait_until

pytestmark = pytest.mark.ros


def test_the_choice_the_fallback_and_a_bad_name(ros_context, monkeypatch):
    from rclpy.executors import SingleThreadedExecutor

    from bridge_sim.errors import RosError
    from bridge_sim.ros.lifecycle import executor_kind, make_executor

    monkeypatch.delenv('BRIDGE_SIM_EXECUTOR', raising=False)
    assert executor_kind(make_executor(ros_context)) == 'events'
    assert executor_kind(make_executor(ros_context, 'single')) == 'single'
    monkeypatch.setenv('BRIDGE_SIM_EXECUTOR', 'single')
    assert executor_kind(make_executor(ros_context)) == 'single'
    assert executor_kind(make_executor(ros_context, 'events')) == 'events'  # the parameter
    monkeypatch.delenv('BRIDGE_SIM_EXECUTOR')
    with pytest.raises(RosError, match=r"executor 'multi' is not one of events, single"):
        make_executor(ros_context, 'multi')
    # an rclpy without rclpy.experimental (older than Jazzy's 7.1): the fallback
    monkeypatch.setitem(sys.modules, 'rclpy.experimental', None)
    assert isinstance(make_executor(ros_context, 'events'), SingleThreadedExecutor)


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_a_session_takes_the_nodes_executor_parameter(domain_id, executor):
    from rclpy.parameter import Parameter

    from bridge_sim.ros.lifecycle import RosSession, executor_kind
    from bridge_sim.ros.node import BridgeNode

    with RosSession(signals=False, domain_id=domain_id) as ros:
        node = ros.add(BridgeNode(context=ros.context, parameter_overrides=[
            Parameter('executor', value=executor)]))
        assert executor_kind(ros.executor) == executor
        ticks = node.ticks
        assert ros.spin(until=lambda: node.ticks > ticks + 10, timeout_s=10) == 'done'
        node.close()


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_shutdown_from_another_thread_stops_spin_cleanly(domain_id, executor, monkeypatch):
    """What rclpy's signal handler does: try_shutdown on the context from another thread,
    at any moment of the spin loop (a wait may be starting): 'signal', no exception."""
    import rclpy

    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.node import BridgeNode

    monkeypatch.setenv('BRIDGE_SIM_EXECUTOR', executor)
    for delay in (0.0, 0.05, 0.3):
        with RosSession(signals=False, domain_id=domain_id) as ros:
            node = ros.add(BridgeNode(context=ros.context))
            t = threading.Timer(delay, rclpy.try_shutdown, kwargs={'context': ros.context})
            t.start()
            try:
                assert ros.spin(timeout_s=20) == 'signal'
            finally:
                t.join()
                node.close()
        assert wait_until(lambda: not ros.context.ok(), 1)


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_a_spin_to_a_deadline_serves_the_timer_and_the_wind(domain_id, executor):
    """``spin`` without a predicate (the bridge node's: until a signal) serves whole spans
    in the executor's own loop (``lifecycle.spin_for``): the tick timer runs, a wind
    message from another node is applied, and each span ends at its deadline."""
    import rclpy
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64

    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.node import BridgeNode

    with RosSession(signals=False, domain_id=domain_id) as ros:
        node = ros.add(BridgeNode(context=ros.context, parameter_overrides=[
            Parameter('executor', value=executor), Parameter('initial_wind_speed', value=20.0)]))
        peer = ros.add(rclpy.create_node('wind_peer', context=ros.context))
        pub = peer.create_publisher(Float64, 'wind/speed', 10)
        ticks = node.ticks
        for _ in range(200):  # at most 40 s on a loaded machine
            pub.publish(Float64(data=31.5))
            assert ros.spin(timeout_s=0.2) == 'timeout'
            if node.rt.wind == 31.5 and node.ticks > ticks + 10:
                break
        assert node.rt.wind == 31.5 and node.ticks > ticks + 10
        node.close()
