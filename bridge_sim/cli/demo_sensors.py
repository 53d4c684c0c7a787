"""The demo's sensors: a rate that shows the modes (never below 5 x the highest one
the sensors are meant to show) and the real-time factor it affords."""
from __future__ import annotations

#: accelerometer rate of the turbulent demo [Hz of bridge time] where the run affords it
DEMO_SENSOR_RATE = 5.0
#: Imu messages a sensor may publish a wall second (rate x real-time factor)
MAX_IMU_PER_S = 1000.0
#: a sensor samples at least this many times the highest frequency it is meant to show
SAMPLES_PER_CYCLE = 5.0
#: sensor rates offered [Hz]: each a whole number of the node's time steps
NICE_RATES = (1.0, 2.0, 2.5, 4.0, 5.0, 8.0, 10.0, 20.0, 25.0)


def shown_frequency_hz(params) -> float:
    """The highest frequency the demo's sensors are meant to show [Hz]: the first
    antisymmetric and the first symmetric mode, the two candidates to gallop first."""
    from bridge_sim.physics.model.msm import analyse_modes

    return max(a.frequency_hz for a in analyse_modes(params, 1))


def sensor_plan(rtf: float, f_show_hz: float,
                prefer_lowest: bool = False) -> tuple[float, float, str | None]:
    """(sensor rate [Hz], real-time factor, note or None). The rate is DEMO_SENSOR_RATE
    when rate x factor stays within MAX_IMU_PER_S; else the lowest NICE_RATES at or above
    SAMPLES_PER_CYCLE x f_show_hz (never below it: a sensor sampled slower cannot show the
    modes, and an identification from it is meaningless), with the real-time factor lowered
    to what that rate allows; the note says so. prefer_lowest: that lowest rate always."""
    if DEMO_SENSOR_RATE * rtf <= MAX_IMU_PER_S and not prefer_lowest:
        return DEMO_SENSOR_RATE, rtf, None
    need = SAMPLES_PER_CYCLE * f_show_hz
    rate = next((r for r in NICE_RATES if r >= need), need)
    if rate * rtf <= MAX_IMU_PER_S:
        return rate, rtf, None
    slower = MAX_IMU_PER_S / rate
    return rate, slower, (
        f'sensors at {rate:g} Hz (>= {SAMPLES_PER_CYCLE:g} x {f_show_hz:.3g} Hz, the highest '
        f'mode they show) allow at most {MAX_IMU_PER_S:g} / {rate:g} = {slower:g}x real '
        f'time: running at {slower:g}x instead of {rtf:g}x')


def _monitoring_parameters(args, rate: float) -> list:
    from rclpy.parameter import Parameter

    if not args.turbulence:
        return []
    return [Parameter('turbulence_intensity', value=float(args.turbulence)),
            Parameter('turbulence_seed', value=int(args.turbulence_seed)),
            Parameter('sensors', value=True),
            Parameter('sensor_rate', value=float(rate))]
