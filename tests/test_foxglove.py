"""Foxglove (issue 23.7): the layout generated for a bridge's namespace selects that
bridge's diagnostics and plots its accelerometers; checked against a real node's own
topics and /diagnostics status on DDS."""
from __future__ import annotations

import json
import re

import pytest

from conftest import REPO, bridge_node, spin_until

pytestmark = pytest.mark.ros


def _topics_of(layout: dict) -> set[str]:
    """Every topic a layout names (3D topics, plot paths, diagnostics)."""
    out = set()
    for cfg in layout['configById'].values():
        out |= set(cfg.get('topics', {}))
        for p in cfg.get('paths', []):
            out.add(re.match(r'^(/[^.]+)\.', p['value']).group(1))
        if 'topicToRender' in cfg:
            out.add(cfg['topicToRender'])
    return out


def test_shipped_layout_is_the_generated_one():
    from bridge_sim.ros.foxglove_layout import dumps, layout

    shipped = (REPO / 'bridge_sim' / 'config' / 'foxglove_layout.json').read_text()
    assert shipped == dumps(layout()), 'regenerate: python -m bridge_sim.ros.foxglove_layout'
    assert json.loads(shipped)['configById']['DiagnosticStatusPanel!bridge'][
        'selectedHardwareId'] == '/bridge_sim'


@pytest.mark.parametrize('ns', ['/', '/b1'])
def test_layout_matches_a_real_node_in_its_namespace(ros_context, ns):
    """The layout for ``ns`` names only topics the node publishes there (with sensors on)
    and selects the status the node publishes on /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from bridge_sim.ros.foxglove_layout import layout

    node, ex = bridge_node(ros_context, ns=ns, sensors=True, real_time_factor=5.0)
    lis = Node('layout_check', context=ros_context)
    diags = []
    lis.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    ex.add_node(lis)
    lay = layout(namespace=ns)
    want = _topics_of(lay)
    try:
        # the wind topic is subscribed, the rest published: all are on the graph
        def present():
            return want <= {name for name, _ in node.get_topic_names_and_types()}

        assert spin_until(ex, lambda: present() and diags, timeout=20), \
            want - {name for name, _ in node.get_topic_names_and_types()}
        status = diags[-1].status[0]
        panel = lay['configById']['DiagnosticStatusPanel!bridge']
        assert (panel['selectedHardwareId'], panel['selectedName']) == \
            (status.hardware_id, status.name)
        assert lay['configById']['DiagnosticSummary!bridge']['hardwareIdFilter'] == \
            status.hardware_id
        accel = lay['configById']['Plot!accelerometers']['paths']
        assert sorted(p['value'] for p in accel) == sorted(
            f'{node.resolve_topic_name(t)}.linear_acceleration.z'
            for t in node.imu.topics.values())
        if ns != '/':
            assert all(t.startswith(ns + '/') or t == '/diagnostics' for t in want)
    finally:
        node.close()


def test_layout_command_writes_a_namespaced_layout(tmp_path, capsys):
    from bridge_sim.ros.foxglove_layout import main

    out = tmp_path / 'b2.json'
    assert main(['--namespace', '/b2', '--stations', '0.5', '-o', str(out)]) == 0
    lay = json.loads(out.read_text())
    assert [p['value'] for p in lay['configById']['Plot!accelerometers']['paths']] == \
        ['/b2/sensors/mid/imu.linear_acceleration.z']
    assert main(['-o', str(out)]) == 2  # never overwrites
    assert 'cannot write' in capsys.readouterr().err
    assert main(['--stations', '1.5']) == 2
