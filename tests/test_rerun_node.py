"""The real node with a RerunSink (what `bridge-sim run --rerun save` does): real rclpy and
DDS, a real .rrd verified by rerun and read back."""
from __future__ import annotations

import pytest

pytest.importorskip('rerun')
from support.rerun import PER_FRAME_ENTITIES, read_rrd, verify


@pytest.mark.ros
def test_live_node_run_to_rrd(tmp_path, ros_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import PointCloud2

    from bridge_sim.ros.node import make_node
    from msgs_adapter.rerun import RerunSink, start_viewer
    from msgs_adapter.ros_msgs import ns_from_time
    from support.ros import spin_until, ticks_on_time

    node = make_node(ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=100.0),
        Parameter('initial_wind_speed', value=38.0)])
    # ticks exactly on time and within budget: each frame is 2 s of bridge time however
    # loaded the machine (the fresh-clone run under load saw 77.2 s for 41 frames when
    # only the clock was pinned: slow steps did not fit; late ticks: tests/test_pacer.py)
    ticks_on_time(node)
    path = tmp_path / 'live.rrd'
    sink = RerunSink(start_viewer('save', str(path), announce=lambda s: None),
                     node.rt.params, node.rt.msm)
    node.sinks.append(sink)
    lis = Node('listener', context=ros_context)
    stamps = []
    lis.create_subscription(PointCloud2, 'deck/points',
                            lambda m: stamps.append(ns_from_time(m.header.stamp)), 50)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(lis)
    assert spin_until(ex, lambda: len(stamps) > 40, timeout=20)
    node.timer.cancel()
    # the samples in flight arrive: until the listener has every frame the sink drew
    # (the publisher sink and the Rerun sink get the same frames)
    spin_until(ex, lambda: len(stamps) >= sink.frames, timeout=5)
    n_frames = sink.frames
    node.close()
    lis.destroy_node()
    node.destroy_node()
    verify(path)
    data = read_rrd(path)
    deck = data['/bridge/deck']
    assert deck['rows'] == n_frames
    assert set(stamps) <= set(deck['sim_time'])  # the same epoch-anchored stamps
    # 100x real time at 50 ticks per second: 2 s of bridge time per frame, in whole
    # integrator steps (what the last step leaves over: less than one step)
    span = deck['sim_time'][-1] - deck['sim_time'][0]
    assert abs(span - (n_frames - 1) * 100.0 / 50.0 * 1e9) < node.rt.time_step * 1e9
    for ent in PER_FRAME_ENTITIES:
        assert data[ent]['rows'] == n_frames, ent
