"""The node's ROS parameters: declaration from ``sim.config.PARAMETERS``, the integer ->
float rule (at start and live), and the monitoring parameters as a MonitoringConfig.

An integer given for a floating-point parameter is taken as that float, both in
``-p real_time_factor:=100`` at start and in ``ros2 param set /bridge_sim
real_time_factor 20`` later (which sends an INTEGER ParameterValue): rclpy would refuse
the live one as "Wrong parameter type", so a pre-set callback converts it before rclpy
validates the type and the range.
"""
from __future__ import annotations

import difflib

from rclpy.parameter import Parameter

from bridge_sim.errors import RosError
from bridge_sim.sim.config import PARAMETERS, RuntimeConfig

#: parameters of the turbulence, the virtual sensors and the alarms (changeable live)
MONITORING_PARAMETERS = ('turbulence_intensity', 'turbulence_length_scale', 'turbulence_seed',
                         'turbulence_spectrum', 'sensors', 'sensor_stations', 'sensor_rate',
                         'sensor_noise_density', 'sensor_bias', 'sensor_seed',
                         'alarm_accel_warn', 'alarm_accel_error', 'alarm_window',
                         'alarm_hold')
#: the least distance of a sensor station from a support [fraction of the span]
STATION_MARGIN = 1e-9
#: parameters rclpy itself declares on every node
ROS_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: the floating-point parameters (an integer is accepted for them)
FLOAT_PARAMETERS = frozenset(n for n, (d, *_) in PARAMETERS.items() if isinstance(d, float))


def descriptor(name, default, desc, rng, read_only):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(description=desc, read_only=read_only)
    if rng is not None and isinstance(default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                     to_value=float(rng[1]), step=0.0)]
    elif rng is not None:
        d.integer_range = [IntegerRange(from_value=rng[0], to_value=rng[1], step=1)]
    return d


def as_float_where_declared(plist: list[Parameter]) -> list[Parameter]:
    """``plist`` with every INTEGER value of a float parameter turned into that float
    (the node's pre-set callback; pure)."""
    return [Parameter(p.name, value=float(p.value))
            if p.name in FLOAT_PARAMETERS and p.type_ == Parameter.Type.INTEGER else p
            for p in plist]


def _kind(default) -> str:
    """'a float', 'a list of floats (...)': what a parameter with ``default`` takes. A
    list default had no entry: `-p sensor_stations:=[1e-5]` (YAML reads 1e-5 without a
    point as a string) was a KeyError traceback at start."""
    names = {'float': 'float', 'int': 'integer', 'str': 'string', 'bool': 'boolean'}
    if isinstance(default, (list, tuple)):
        item = names.get(type(default[0]).__name__, 'value') if default else 'value'
        hint = (' (write each with a point, 1.0e-5 not 1e-5: YAML reads a number it cannot '
                'take as a float as a string)') if item == 'float' else ''
        return f'a list of {item}s{hint}'
    return 'a ' + names.get(type(default).__name__, type(default).__name__)


def _range_text(rng) -> str:
    return '' if rng is None else f' (range {rng[0]:g}..{rng[1]:g})'


def declare_all(node) -> None:
    """Declare every parameter on ``node``; a value out of range or of the wrong type is
    a BridgeSimError naming it; unknown names given at start are warned about; integers
    for float parameters are accepted at start and, through a pre-set callback, live."""
    from rclpy.exceptions import (
        InvalidParameterTypeException,
        InvalidParameterValueException,
    )

    given = dict(node._parameter_overrides)
    for name, (default, desc, rng, ro) in PARAMETERS.items():
        p = given.get(name)
        if p is not None and isinstance(default, float) and p.type_ == Parameter.Type.INTEGER:
            node._parameter_overrides[name] = Parameter(name, value=float(p.value))
        try:
            node.declare_parameter(name, default, descriptor(name, default, desc, rng, ro))
        except InvalidParameterValueException as exc:
            value = given[name].value if name in given else default
            raise RosError(
                f'parameter {name} := {str(value)[:60]} is out of range {rng[0]:g}..'
                f'{rng[1]:g} ({desc})' if rng is not None else
                f'parameter {name} := {str(value)[:60]!r} is invalid ({desc})') from exc
        except (InvalidParameterTypeException, TypeError, ValueError) as exc:
            value = given[name].value if name in given else default
            raise RosError(
                f'parameter {name} := {str(value)[:60]!r} is not {_kind(default)}'
                f'{_range_text(rng)} ({desc})') from exc
    node.add_pre_set_parameters_callback(as_float_where_declared)
    for name in given:
        if name not in PARAMETERS and name not in ROS_PARAMETERS:
            close = difflib.get_close_matches(name, list(PARAMETERS), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ''
            node.get_logger().warning(
                f'ignoring unknown parameter {name!r}{hint}; `bridge-sim run --help` '
                'lists the parameters')


def monitoring_config(node, params, changes: dict | None = None):
    """MonitoringConfig from the node's parameters (with ``changes`` applied), or None when
    there is neither turbulence nor sensors; a bad value is a BridgeSimError."""
    from rclpy.exceptions import ParameterUninitializedException

    from bridge_sim.sim.alarms import AlarmParams
    from bridge_sim.sim.monitoring import MonitoringConfig, station_name

    v = {}
    for n in MONITORING_PARAMETERS:
        try:
            v[n] = node.get_parameter(n).value
        except ParameterUninitializedException:  # e.g. -p sensor_stations:=[]
            raise RosError(f'{n} has no value (an empty list has no type in ROS): give '
                           'one, e.g. sensor_stations:=[0.5]') from None
    v.update(changes or {})
    # the values of a feature that is off are checked too, exactly as a live change
    # (issue 22): a dormant bad value is refused at start-up, not when switched on
    stations = [float(f) for f in v['sensor_stations']]
    # a station nearer a support than STATION_MARGIN is no station (1 um of a 1 km
    # span); its name (a topic segment) would need hundreds of digits: 1e-320 made a
    # topic name rclpy refused (InvalidTopicNameException, from a peer's live set)
    bad = [f for f in stations if not STATION_MARGIN <= f <= 1.0 - STATION_MARGIN]
    if bad or not stations:
        raise RosError(
            f'sensor_stations {stations[:8]} must be fractions of the span strictly '
            f'between 0 and 1 (0.5 = mid-span), at least one, each at least '
            f'{STATION_MARGIN:g} of the span from a support')
    if v['turbulence_spectrum'] not in ('kaimal', 'von_karman'):
        raise RosError(f"turbulence_spectrum {str(v['turbulence_spectrum'])[:40]!r} "
                             "must be 'kaimal' or 'von_karman'")
    try:
        config = MonitoringConfig(
            turbulence_intensity=float(v['turbulence_intensity']),
            turbulence_length_scale=float(v['turbulence_length_scale']),
            turbulence_seed=int(v['turbulence_seed']),
            turbulence_spectrum=v['turbulence_spectrum'],
            sensor_stations=tuple(f * params.span for f in stations),
            sensor_names=tuple(station_name(f) for f in stations),
            sensor_rate=float(v['sensor_rate']) if v['sensors'] else 0.0,
            sensor_noise_density=float(v['sensor_noise_density']),
            sensor_bias=float(v['sensor_bias']), sensor_seed=int(v['sensor_seed']),
            alarm=AlarmParams(accel_warn=float(v['alarm_accel_warn']),
                              accel_error=float(v['alarm_accel_error']),
                              window=float(v['alarm_window']), hold=float(v['alarm_hold'])))
    except ValueError as exc:  # the monitoring modules' errors are ValueErrors
        raise RosError(str(exc)) from None
    return None if v['turbulence_intensity'] == 0 and not v['sensors'] else config


def runtime_config(get) -> RuntimeConfig:
    """The runtime's configuration from the node's parameters (``get(name)`` -> value):
    the bridge seconds of one publish tick and the sensors' sampling period go with it,
    so an automatic time step divides them."""
    return RuntimeConfig(
        n_intervals=get('n_intervals'), time_step=get('time_step'),
        initial_mode=get('initial_mode'), initial_amplitude=get('initial_amplitude'),
        initial_wind_speed=get('initial_wind_speed'), max_wind_speed=get('max_wind_speed'),
        allow_coarse_time_step=get('allow_coarse_time_step'),
        tick_s=get('real_time_factor') / get('publish_rate'),
        sample_s=1.0 / get('sensor_rate') if get('sensors') else 0.0)


def clock_choice(get) -> tuple[bool, bool]:
    """(use_sim_time, publish_clock): one timeline on the graph, the node's own /clock or
    another node's it follows; RosError for neither."""
    use_sim_time = bool(get('use_sim_time'))
    if not get('publish_clock') and not use_sim_time:
        raise RosError(
            'publish_clock:=false would stamp messages in bridge time that nothing on '
            'the graph publishes: keep publish_clock (the default), or follow another '
            "node's /clock with use_sim_time:=true")
    return use_sim_time, bool(get('publish_clock')) and not use_sim_time
