"""Watch a bridge's accelerometers and forecast galloping from them alone, live.

    bridge-sim monitor                               # beside 'bridge-sim run' (sensors on)
    bridge-sim monitor --window 1800 --hop 600 --margin-warn 5 --save monitor.rrd
    bridge-sim monitor --namespace /bridge1 --duration 600 --json forecast.json

A separate ROS 2 node (``bridge_sim.ros.monitor``; its parameters can also be set with
--ros-args -p NAME:=VALUE): it subscribes every sensors/*/imu topic it finds and
wind/speed, identifies each window of sensor time (SSI-cov) in a worker thread, and
publishes monitor/modes, monitor/forecast (JSON in std_msgs/String) and /diagnostics
(WARN when the forecast band's lower end is less than --margin-warn above the highest
wind seen). One line is printed per window. Stops on Ctrl-C / SIGTERM (exit 130) or
after --duration wall seconds (exit 0); --json then holds the last forecast.
"""
from __future__ import annotations

import json
import os

from bridge_sim.cli import common as C
from bridge_sim.cli.rerun_args import add_rerun_args, choose


def add_arguments(parser):
    s = C.real(1.0, 1e6, unit='s')
    parser.add_argument('--window', type=C.real(10.0, 1e6, unit='s'), default=None,
                        help='seconds of sensor time per identified window (default 1800)')
    parser.add_argument('--hop', type=s, default=None,
                        help='sensor seconds between the ends of two windows (default 600)')
    parser.add_argument('--margin-warn', type=C.real(0.0, 1e3, unit='m/s'), default=None,
                        help='WARN below this margin between the band and the highest '
                        'wind [m/s] (default 5)')
    parser.add_argument('--fmin', type=C.real(1e-3, 1e3, unit='Hz'), default=None,
                        help='lowest frequency searched [Hz] (default 0.1)')
    parser.add_argument('--fmax', type=C.real(0.0, 1e3, unit='Hz'), default=None,
                        help='highest frequency searched [Hz] (default 0.4 x sensor rate)')
    parser.add_argument('--namespace', type=C.namespace, default=None,
                        help='the bridge namespace (default: the root)')
    parser.add_argument('--duration', type=C.real(0.1, 1e9, unit='s'), default=None,
                        help='stop after this many wall seconds (default: until Ctrl-C)')
    parser.add_argument('--json', default=None, metavar='OUT.json',
                        help='write the last forecast (monitor/forecast JSON) here at the end')
    parser.add_argument('--force', action='store_true', help='overwrite --json')
    add_rerun_args(parser, 'no Rerun output (the monitor publishes on ROS 2 only)')


def overrides(args) -> list:
    """ROS parameter overrides from the command's flags (None: the node's default)."""
    from rclpy.parameter import Parameter

    pairs = (('window_s', args.window), ('hop_s', args.hop),
             ('margin_warn_m_per_s', args.margin_warn), ('fmin_hz', args.fmin),
             ('fmax_hz', args.fmax))
    return [Parameter(n, value=float(v)) for n, v in pairs if v is not None]


def main(args) -> int:
    from bridge_sim.io import check_output_file, write_file_atomic
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.monitor import MonitorNode, forecast_doc

    out = (check_output_file(args.json, '--json', force=args.force)
           if args.json is not None else None)
    choice = choose(args, 'off')
    if choice is not None and choice.mode == 'save':  # the one output path, as run's
        check_output_file(choice.target, '--save', force=args.force, suffixes=('.rrd',))
    if args.namespace is not None:  # as rclpy would refuse it, but before any work
        from bridge_sim.cli.common import check_namespace

        check_namespace(args.namespace, '--namespace')
    from bridge_sim.io import inputs_checked

    inputs_checked('monitor')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    view = None
    if choice is not None:
        from msgs_adapter.rerun.early_warning import EarlyWarningView, blueprint

        viewer = choice.start(application_id='bridge_sim_monitor', blueprint=blueprint())
        view = EarlyWarningView(viewer.rec, args.margin_warn if args.margin_warn is not None
                                else 5.0)

    def on_update(result, outlook, reason):
        print(result.describe(detail=False) if result is not None else reason, flush=True)
        fc = outlook.forecast
        print(f'  forecast {fc.critical_wind_m_per_s:.2f} m/s [{fc.low_m_per_s:.2f}, '
              f'{fc.high_m_per_s:.2f}], margin {fc.margin_m_per_s:.2f} m/s'
              if fc is not None else f'  {outlook.reason}', flush=True)
        g = getattr(outlook, 'governing', None)
        if g is not None and (fc is None or g.frequency_hz != fc.mode_frequency_hz):
            print(f'  warning on mode {g.frequency_hz:.4g} Hz from '
                  f'{g.earliest_m_per_s:.2f} m/s: {g.why}', flush=True)
        if view is not None:
            view.update(result, outlook)

    with RosSession(args.ros_args, prog='bridge-sim-monitor') as ros:
        node = ros.add(MonitorNode(context=ros.context, namespace=args.namespace,
                                   parameter_overrides=overrides(args), on_update=on_update))
        try:
            why = ros.spin(timeout_s=args.duration)
        finally:
            node.close()
            if out is not None and node.outlook is not None:
                write_file_atomic(out, json.dumps(forecast_doc(node.outlook,
                                                               len(node.live.windows)),
                                                  indent=1), force=args.force, flag='--json')
                print(f'forecast written to {out}')
            if view is not None:
                viewer.close()
    return 130 if why == 'signal' else 0
