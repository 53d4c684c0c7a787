"""The Foxglove layout of a bridge: generated for its namespace, node name and sensors.

``layout(namespace='/b1')`` gives the panels of the shipped
``bridge_sim/config/foxglove_layout.json`` (which is ``layout()``) with every relative
topic under ``/b1``, the diagnostics panels selecting this bridge's status (the node's
hardware_id and status name, as ``BridgeNode._publish_diagnostics`` writes them) and one
acceleration plot per virtual accelerometer. ``/diagnostics`` and ``/clock`` stay
global, as ROS has them. From the shell::

    python -m bridge_sim.ros.foxglove_layout --namespace /b1 -o b1_layout.json

Pure (no ROS import): topic names through ``sim.topics.resolve``.
"""
from __future__ import annotations

import argparse
import json
import sys

from bridge_sim.sim import topics as T
from bridge_sim.sim.config import PARAMETERS

DEFAULT_STATIONS = tuple(PARAMETERS['sensor_stations'][0])


def _fqn(namespace: str, node_name: str) -> str:
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{node_name}'


def diagnostics_ids(namespace: str = '/', node_name: str = 'bridge_sim') -> tuple[str, str]:
    """(hardware_id, status name) of the node's /diagnostics status."""
    fqn = _fqn(namespace, node_name)
    return fqn, f'bridge_sim: {fqn}'


def _plot(title: str, paths: list[tuple[str, str]]) -> dict:
    return {'title': title, 'paths': [{'value': v, 'enabled': True,
                                       'timestampMethod': 'receiveTime', 'label': label}
                                      for v, label in paths],
            'showLegend': True, 'legendDisplay': 'floating', 'isSynced': True,
            'xAxisVal': 'timestamp'}


def layout(namespace: str = '/', node_name: str = 'bridge_sim',
           stations: tuple[float, ...] = DEFAULT_STATIONS, frame_id: str = 'bridge',
           span_m: float = 195.0) -> dict:
    """The layout (a JSON-able dict) of the bridge ``node_name`` in ``namespace``."""
    from bridge_sim.sim.monitoring import station_name

    r = lambda t: T.resolve(t, namespace)  # noqa: E731
    hw, name = diagnostics_ids(namespace, node_name)
    sensors = [station_name(f) for f in stations]
    config = {
        '3D!bridge': {
            'followTf': frame_id, 'followMode': 'follow-pose',
            'scene': {'enableStats': False, 'backgroundColor': '#15181d'},
            'cameraState': {'perspective': True, 'distance': 1.33 * span_m, 'phi': 70,
                            'thetaOffset': 0, 'targetOffset': [span_m / 2, 0, 0],
                            'target': [0, 0, 0], 'targetOrientation': [0, 0, 0, 1],
                            'fovy': 45, 'near': 0.5, 'far': 5000},
            'topics': {r(T.MARKERS): {'visible': True},
                       r(T.POINTS): {'visible': True, 'pointSize': 4, 'colorField': 'z',
                                     'colorMode': 'colormap', 'colorMap': 'turbo'}},
            'layers': {'grid': {'layerId': 'foxglove.Grid', 'visible': True,
                                'frameId': frame_id, 'size': 2 * span_m, 'divisions': 20,
                                'position': [span_m / 2, 0, -10]}},
        },
        'Plot!amplitudes': _plot('amplitudes [m]', [
            (f'{r(T.MODAL_AMPLITUDE)}.data', 'FD (tracked mode)'),
            (f'{r(T.MSM_AMPLITUDE)}.data', 'MSM amplitude equation'),
            (f'{r(T.MSM_STEADY)}.data', 'steady a+'),
            (f'{r(T.MODE_AMPLITUDES)}.data[0]', 'A1'),
            (f'{r(T.MODE_AMPLITUDES)}.data[1]', 'S1')]),
        'Plot!wind': _plot('wind [m/s]', [(f'{r(T.WIND)}.data', 'wind speed')]),
        'Plot!accelerometers': _plot(
            'vertical acceleration [m/s^2] (REP 145: +9.81 at rest)',
            [(f"{r(f'sensors/{s}/imu')}.linear_acceleration.z", s) for s in sensors]),
        'DiagnosticSummary!bridge': {'topicToRender': T.DIAGNOSTICS, 'sortByLevel': True,
                                     'hardwareIdFilter': hw, 'pinnedIds': []},
        'DiagnosticStatusPanel!bridge': {'topicToRender': T.DIAGNOSTICS,
                                         'selectedHardwareId': hw, 'selectedName': name,
                                         'collapsedSections': []},
    }
    return {
        'configById': config, 'globalVariables': {}, 'userNodes': {},
        'linkedGlobalVariables': [], 'playbackConfig': {'speed': 1},
        'layout': {
            'direction': 'row', 'first': '3D!bridge',
            'second': {
                'direction': 'column',
                'first': {'direction': 'column',
                          'first': {'direction': 'column', 'first': 'Plot!amplitudes',
                                    'second': 'Plot!wind', 'splitPercentage': 65},
                          'second': 'Plot!accelerometers', 'splitPercentage': 65},
                'second': {'direction': 'row', 'first': 'DiagnosticSummary!bridge',
                           'second': 'DiagnosticStatusPanel!bridge',
                           'splitPercentage': 40},
                'splitPercentage': 70},
            'splitPercentage': 55},
    }


def dumps(d: dict) -> str:
    return json.dumps(d, indent=2) + '\n'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m bridge_sim.ros.foxglove_layout',
                                 description='Write the Foxglove layout of a bridge.')
    ap.add_argument('--namespace', default='/', help="the bridge's namespace (default /)")
    ap.add_argument('--node-name', default='bridge_sim')
    ap.add_argument('--stations', type=float, nargs='+', default=list(DEFAULT_STATIONS),
                    help='sensor_stations of the node (fractions of the span)')
    ap.add_argument('-o', '--output', default='-', help='file to write (default: stdout)')
    args = ap.parse_args(argv)
    bad = [f for f in args.stations if not 0.0 < f < 1.0]
    if bad:
        print(f'foxglove_layout: error: --stations {bad} must be fractions of the span '
              'strictly between 0 and 1', file=sys.stderr)
        return 2
    text = dumps(layout(args.namespace, args.node_name, tuple(args.stations)))
    if args.output == '-':
        sys.stdout.write(text)
        return 0
    try:
        with open(args.output, 'x', encoding='utf-8') as fh:
            fh.write(text)
    except OSError as exc:
        print(f'foxglove_layout: error: cannot write {args.output}: {exc.strerror} '
              '(give a new file)', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
