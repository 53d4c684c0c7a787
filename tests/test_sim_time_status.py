"""use_sim_time (issue 29.3): "behind" is judged against the clock the node follows, as lag
in that clock's own time; a clock that jumps back is logged once and reported in
/diagnostics while the node waits. A real /clock publisher on the node's context."""
import pytest

from support.ros import bridge_node, spin_until

pytestmark = pytest.mark.ros


class Events:
    """A sink that keeps the node's events."""

    def __init__(self):
        self.events = []

    def frame(self, frame):
        pass

    def event(self, ev):
        self.events.append(ev)

    def close(self):
        pass


def test_lag_jump_back_and_a_stopped_clock(ros_context):
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    sink = Events()
    node, ex = bridge_node(ros_context, sinks=[sink], use_sim_time=True,
                           publish_clock=False, real_time_factor=1.0)
    peer = Node('clock_source', context=ros_context)
    pub = peer.create_publisher(Clock, '/clock', 10)
    ex.add_node(peer)
    t0 = 1_000_000_000_000  # clock time of its first message [ns]

    def send(ns):
        m = Clock()
        m.clock.sec, m.clock.nanosec = divmod(int(ns), 10**9)
        pub.publish(m)

    def status():
        d = node.diagnostics()
        return d.level.label, d.message

    try:
        assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 10)
        # one burst of clock, then the clock stops: the node catches up and is OK (it
        # said 'behind real time: factor 0 of 1' before, forever)
        for k in range(20):
            send(t0 + k * 100_000_000)
            spin_until(ex, lambda: False, 0.02)
        assert spin_until(ex, lambda: abs(node.rt.sim_time_s - 1.9) < 0.03, 10), \
            node.rt.sim_time_s
        spin_until(ex, lambda: False, 1.5)  # the pacer's 1 s window sees factor 0
        assert status()[0] == 'ok', status()
        # the clock leaps 2000 s: more than a tick's budget, the node lags in clock time
        send(t0 + 2000 * 10**9)
        assert spin_until(ex, lambda: node.loop.follower.latest_ns == t0 + 2000 * 10**9, 5)
        lagging = node.loop.follower.lag_s(node.rt.sim_time_s)
        if lagging > 1.0:  # a fast machine may catch up within a tick
            assert status()[0] == 'warn' and 'behind the followed /clock' in status()[1]
        assert spin_until(ex, lambda: node.rt.sim_time_s > 1999.9, 60), node.rt.sim_time_s
        assert status()[0] == 'ok', status()
        # a jump back: one warning, /diagnostics WARN while the node waits
        n = len(sink.events)
        send(t0 + 1000 * 10**9)
        assert spin_until(ex, lambda: node.loop.follower.went_back == 1, 5)
        spin_until(ex, lambda: False, 0.3)
        jumps = [e for e in sink.events[n:] if 'went back' in e.text]
        assert len(jumps) == 1 and jumps[0].level.label == 'warn', sink.events[n:]
        level, message = status()
        assert level == 'warn' and 'went back' in message, (level, message)
        assert node.diagnostics().values['clock_jumps_back'] == 1
        sim = node.rt.sim_time_s
        send(t0 + 1500 * 10**9)  # still behind the bridge: it holds, no second warning
        spin_until(ex, lambda: False, 0.3)
        assert node.rt.sim_time_s == sim and status()[0] == 'warn'
        assert len([e for e in sink.events[n:] if 'went back' in e.text]) == 1
        send(t0 + 2001 * 10**9)  # past the bridge again: it follows, OK
        assert spin_until(ex, lambda: node.rt.sim_time_s > 2000.9, 10)
        assert status()[0] == 'ok', status()
    finally:
        node.close()
        peer.destroy_node()
