"""Simulated accelerometer records for the tests: a buffeted FD run with virtual sensors
(no ROS) and a bag of its Imu samples written as the node writes them."""
from __future__ import annotations

from bridge_sim.physics.fd.simulation import FDSimulation
from bridge_sim.physics.model.modes import get_mode
from bridge_sim.physics.model.msm import ModalMSM
from bridge_sim.physics.model.params import BridgeParams
from bridge_sim.sim.monitoring import Monitor, MonitoringConfig

P = BridgeParams.case_study()
F_A1 = ModalMSM(P, get_mode(P.rho2, P.Lambda2, 'antisymmetric', 1)).frequency_hz
F_S1 = ModalMSM(P, get_mode(P.rho2, P.Lambda2, 'symmetric', 1)).frequency_hz

def buffeted_run(T=1500.0, U=20.0, N=32, dt_s=0.04, rate=25.0, seed=1, stations=()):
    s = FDSimulation(P, N, dt_s * P.Omega)
    s.set_wind(P.u_from_U(U))
    m = Monitor(P, N, dt_s, MonitoringConfig(turbulence_intensity=0.1, sensor_rate=rate,
                                             turbulence_seed=seed, psd_window=T,
                                             sensor_stations=stations,
                                             sensor_names=('quarter', 'mid')[:len(stations)]))
    m.advance(s, int(200 / dt_s))  # spin-up (several decay times of A1)
    out = m.advance(s, int(T / dt_s))
    return m, out.samples


def description_text(params) -> str:
    """The bridge/description a node running ``params`` publishes (its own code path)."""
    from bridge_sim.sim import description as D
    from bridge_sim.sim.config import RuntimeConfig
    from bridge_sim.sim.runtime import BridgeRuntime

    return D.dumps(D.describe(BridgeRuntime(params, RuntimeConfig(n_intervals=16))))


def write_sensor_bag(path, batch, wind, custom_data=None, description=None, gravity=True,
                     said=None):
    """A bag of ``batch``'s Imu samples and ``wind`` [m/s] every 25 samples, as the node
    writes them: readings with +g (REP 145, the default) or without (recordings from before
    issue 23); ``said``: the sensor_gravity [m/s^2] its /diagnostics states (None: no
    diagnostics); optionally the first recordings' custom_data and a bridge/description
    text (first message)."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64, String

    from bridge_sim.ros.sensors import IMU_TYPE, imu_frame, imu_msg, imu_topic
    from bridge_sim.sim.config import PARAMETERS
    from bridge_sim.sim.frame import Diag
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import BagWriter

    # the node's Imu frames at its defaults (frame_id, no namespace): bridge/sensor_<name>
    frames = {n: imu_frame(PARAMETERS['frame_id'].default, '/', n) for n in batch.names}
    with BagWriter(path, log_time='sim', custom_data=custom_data) as bag:
        if description is not None:
            ns = int(round(batch.times_s[0] * 1e9))
            bag.write('/bridge/description', 'std_msgs/msg/String',
                      serialize_message(String(data=description)), ns, ns)
        for i, t in enumerate(batch.times_s):
            ns = int(round(t * 1e9))
            if i % 25 == 0:
                bag.write('/wind/speed', 'std_msgs/msg/Float64',
                          serialize_message(Float64(data=wind)), ns, ns)
            if said is not None and i % 100 == 0:
                d = rm.diagnostics_msg(ns, 'bridge_sim: /bridge_sim', '/bridge_sim', 'ok',
                                       'ok', {Diag.SENSOR_GRAVITY: said})
                bag.write('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                          serialize_message(d), ns, ns)
            for k, name in enumerate(batch.names):
                msg = imu_msg(ns, frames[name], batch.accel[i, k], batch.variance,
                              include_gravity=gravity)
                bag.write('/' + imu_topic(name), IMU_TYPE, serialize_message(msg), ns, ns)


def stepped_csv(path, truth, stations, fractions, *, hold_s=1800.0, seed=1, wind=True,
                fs=5.0):
    """A logger's CSV of ``truth``'s first two modes of each kind at ``stations`` [m from
    the left tower] (``identification.synthetic.stepped_modal_record``: modal oscillators
    discretised exactly, the state carried across each step of the wind), the wind held
    at each of ``fractions`` of the truth's Uc for ``hold_s``; columns time_s,
    wind_m_per_s (unless ``wind`` is False), s0, s1, ..."""
    import numpy as np

    from bridge_sim.calibration.model import model_modes
    from bridge_sim.identification.synthetic import stepped_modal_record
    from bridge_sim.physics.model.msm import critical_mode

    modes = list(model_modes(truth, 2).values())
    uc = critical_mode(truth, 2).Uc
    shapes = np.column_stack([m.shape_at(stations, truth.span) for m in modes])

    def at(U):
        f = np.array([m.frequency_hz for m in modes])
        z = np.array([float(m.damping_ratio(U)) for m in modes])
        return f, z, np.sqrt(z / f)

    winds = [f * uc for f in fractions]
    y = stepped_modal_record(at, [(U, hold_s) for U in winds], shapes, fs, seed=seed,
                             spin_up_s=600.0)
    cols = [np.arange(y.shape[0]) / fs] + \
        ([np.repeat(winds, int(hold_s * fs))] if wind else []) + list(y.T)
    head = 'time_s,' + ('wind_m_per_s,' if wind else '') + \
        ','.join(f's{j}' for j in range(len(stations)))
    np.savetxt(path, np.column_stack(cols), delimiter=',', header=head, comments='',
               fmt='%.7g')
    return path
