"""Watch a bridge's accelerometers and forecast galloping from them alone, live.

    bridge-sim monitor                               # beside 'bridge-sim run' (sensors on)
    bridge-sim monitor --window 1800 --hop 600 --margin-warn 5 --save monitor.rrd
    bridge-sim monitor --namespace /bridge1 --duration 600 --json forecast.json
    bridge-sim monitor --config design.yaml          # and the calibrated twin, live

A separate ROS 2 node (``bridge_sim.ros.monitor``; its parameters can also be set with
--ros-args -p NAME:=VALUE): it subscribes every sensors/*/imu topic it finds and
wind/speed, identifies each window of sensor time (SSI-cov) in a worker thread, and
publishes monitor/modes, monitor/forecast (JSON in std_msgs/String) and /diagnostics
(WARN when the forecast band's lower end is less than --margin-warn above the highest
wind seen). With --config DESIGN.yaml (the parameter config_file) it also recalibrates
the design from every window after each one, in its worker thread, and publishes the
calibrated forecast on monitor/twin (JSON 'bridge-sim-twin/1') and in /diagnostics
(twin_*); the earlier of the twin's and the data's warning winds governs WARN. One line
is printed per window (and per recalibration). Stops on Ctrl-C / SIGTERM (exit 130) or
after --duration wall seconds (exit 0); --json then holds the last forecast
(and the twin's last document under 'twin').
"""
from __future__ import annotations

import os

from bridge_sim.cli import common as C
from bridge_sim.cli.rerun_args import add_rerun_args, choose
from bridge_sim.io.output import json_text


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
    parser.add_argument('--config', default=None, metavar='DESIGN.yaml',
                        help='the design bridge file: recalibrate it after each window and '
                        'publish the calibrated forecast on monitor/twin (default: no twin)')
    parser.add_argument('--namespace', type=C.namespace, default=None,
                        help='the bridge namespace (default: the root)')
    parser.add_argument('--duration', type=C.real(0.1, 1e9, unit='s'), default=None,
                        help='stop after this many wall seconds (default: until Ctrl-C)')
    parser.add_argument('--json', default=None, metavar='OUT.json',
                        help='write the last forecast (monitor/forecast JSON; with --config '
                        'the last monitor/twin document under "twin") here at the end')
    parser.add_argument('--force', action='store_true', help='overwrite --json')
    add_rerun_args(parser, 'no Rerun output (the monitor publishes on ROS 2 only)')


def overrides(args) -> list:
    """ROS parameter overrides from the command's flags (None: the node's default)."""
    from rclpy.parameter import Parameter

    pairs = (('window_s', args.window), ('hop_s', args.hop),
             ('margin_warn_m_per_s', args.margin_warn), ('fmin_hz', args.fmin),
             ('fmax_hz', args.fmax))
    out = [Parameter(n, value=float(v)) for n, v in pairs if v is not None]
    if getattr(args, 'config', None):
        out.append(Parameter('config_file', value=str(args.config)))
    return out


def main(args) -> int:
    from bridge_sim.io import check_output_file, write_file_atomic
    from bridge_sim.ros.lifecycle import RosSession
    from bridge_sim.ros.monitor import MonitorNode, forecast_doc
    from bridge_sim.ros.monitor_twin import twin_summary

    out = (check_output_file(args.json, '--json', force=args.force)
           if args.json is not None else None)
    choice = choose(args, 'off')
    if choice is not None and choice.mode == 'save':  # the one output path, as run's
        check_output_file(choice.target, '--save', force=args.force, suffixes=('.rrd',))
    if args.namespace is not None:  # as rclpy would refuse it, but before any work
        from bridge_sim.cli.common import check_namespace

        check_namespace(args.namespace, '--namespace')
    from bridge_sim.ros.monitor import PARAMETERS, check_band

    if not args.ros_args:  # as the node will, before any work (with --ros-args: the node)
        check_band(args.fmin if args.fmin is not None else PARAMETERS['fmin_hz'][0],
                   args.fmax if args.fmax is not None else PARAMETERS['fmax_hz'][0],
                   ('--fmin', '--fmax'))
    if args.config is not None:  # read and checked as the node will, before any work
        from bridge_sim.ros.monitor_twin import load_twin

        load_twin(args.config, '--config')  # one line naming --config
    if not args.ros_args:  # else the node checks its parameters (config_file) first, then
        from bridge_sim.io import inputs_checked  # stops there under the dry check

        inputs_checked('monitor')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    view = None
    if choice is not None:
        from msgs_adapter.rerun.early_warning import EarlyWarningView, blueprint

        viewer = choice.start(application_id='bridge_sim_monitor',
                              blueprint=blueprint(twin=args.config is not None))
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
            print(f'  {g.headline(2)}: {g.why}', flush=True)
        if view is not None:
            view.update(result, outlook)

    def on_twin(doc):
        fc = doc.get('forecast')
        if fc is None:
            print(f"  twin: none ({doc.get('reason')})", flush=True)
        else:
            f = fc['fold_wind_m_per_s']
            fold = 'none' if f['value'] is None else f"{f['value']:.2f} m/s"
            print(f"  {twin_summary(fc, 2)}, fold {fold}, from "
                  f"{doc['calibrated_windows']} window(s)"
                  + (f"; now: {doc['reason']}" if doc.get('reason') else ''), flush=True)
        for m in (doc.get('calibration') or {}).get('misfits') or []:
            print(f"  twin misfit: {m['message']}", flush=True)
        if view is not None:
            view.update_twin(doc)

    with RosSession(args.ros_args, prog='bridge-sim-monitor') as ros:
        node = ros.add(MonitorNode(context=ros.context, namespace=args.namespace,
                                   parameter_overrides=overrides(args), on_update=on_update,
                                   on_twin=on_twin))
        try:
            why = ros.spin(timeout_s=args.duration)
        finally:
            node.close()
            if out is not None and node.outlook is not None:
                doc = forecast_doc(node.outlook, len(node.live.windows))
                if node.twin.doc is not None:
                    doc['twin'] = node.twin.doc
                write_file_atomic(out, json_text(doc, indent=1), force=args.force,
                                  flag='--json')
                print(f'forecast written to {out}')
            if view is not None:
                viewer.close()
    return 130 if why == 'signal' else 0
