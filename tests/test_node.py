"""The bridge node with real rclpy and DDS: in-process nodes on a private context, and
one cross-process test of the installed console scripts."""
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support.ros import Listener, spin_until

pytestmark = pytest.mark.ros

#: [s] deadlines on waits for what a node does at once (a match, a rejection, a few ticks,
#: a service reply): against a hang, not a measurement; a loaded machine (8 CPU burners)
#: took longer than the 5 s these waits had. Each wait returns as soon as it holds.
HANG_S = 120
#: [s] ... and on 3000 bridge seconds asked at 3000x real time (one wall second idle):
#: a loaded node falls behind real time (the physics unchanged, the bridge time lags)
LONG_HANG_S = 600


class BridgeListener(Listener):
    """A plain rclpy node subscribed to what the bridge publishes, with a wind publisher;
    ``data[key]``: the values (Float64) or messages received so far."""

    TOPICS = {'modal': 'deck/modal_amplitude', 'msm': 'msm/amplitude',
              'steady': 'msm/steady_amplitude', 'disp': 'deck/displacement',
              'diag': '/diagnostics', 'clock': '/clock'}

    def __init__(self, ctx, ns='/'):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64, Float64MultiArray

        types = {'modal': Float64, 'msm': Float64, 'steady': Float64,
                 'disp': Float64MultiArray, 'diag': DiagnosticArray, 'clock': Clock}
        super().__init__(Node('listener', namespace=ns, context=ctx),
                         {self.TOPICS[k]: t for k, t in types.items()}, depth=50)
        self.wind = self.node.create_publisher(Float64, 'wind/speed', 10)

    @property
    def data(self) -> dict:
        out = {k: self.messages(t) for k, t in self.TOPICS.items()}
        for k in ('modal', 'msm', 'steady'):
            out[k] = [m.data for m in out[k]]
        return out

    def send_wind(self, value):
        from std_msgs.msg import Float64

        self.wind.publish(Float64(data=float(value)))

    def last_diag(self):
        from msgs_adapter.ros_msgs import diagnostics_values

        return next(iter(diagnostics_values(self.data['diag'][-1]).values()))


#: the executors a node runs on (issue 29.1): tests of what relies on the executor (timers,
#: services, parameter callbacks, the wind subscription, the pacer, shutdown) take both
EXECUTORS = ('events', 'single')


def make(ctx, ns='/', executor='single', **params):
    from rclpy.parameter import Parameter

    from bridge_sim.ros.lifecycle import executor_kind, make_executor
    from bridge_sim.ros.node import make_node

    node = make_node(ctx, namespace=ns,
                     parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    lis = BridgeListener(ctx, ns)
    ex = make_executor(ctx, executor)
    assert executor_kind(ex) == executor
    ex.add_node(node)
    ex.add_node(lis.node)
    return node, lis, ex


def test_gallops_to_a_plus_above_uc(ros_context):
    # U = 39 m/s (u = 0.80, above Uc = 34.2): from 1.6 m the FD amplitude settles on a+
    node, lis, ex = make(ros_context, real_time_factor=3000.0, initial_wind_speed=39.0,
                         initial_amplitude=1.6)
    assert spin_until(ex, lambda: lis.data['diag'] and
                      float(lis.last_diag()['sim_time [s]']) > 3000.0, timeout=LONG_HANG_S)
    steady = lis.data['steady'][-1]
    assert steady == pytest.approx(node.rt.msm.a_plus(node.rt.sim.u) * 195.0, rel=1e-9)
    # issue target: within 1 % of a+ (measured ~0.2 %, the FD-vs-MSM gap of Fig. 5d)
    assert lis.data['modal'][-1] == pytest.approx(steady, rel=0.01)
    assert lis.data['msm'][-1] == pytest.approx(steady, rel=0.01)
    disp = lis.data['disp'][-1]
    assert disp.layout.dim[0].size == 129 and disp.layout.dim[0].label
    assert len(disp.data) == 129 and disp.data[0] == 0.0 and disp.data[-1] == 0.0
    assert lis.last_diag()['regime'] == 'galloping' and lis.last_diag()['level'] == 1  # WARN
    node.close()


def test_decays_below_u_star(ros_context):
    node, lis, ex = make(ros_context, real_time_factor=3000.0, initial_wind_speed=20.0,
                         initial_amplitude=1.5)
    assert spin_until(ex, lambda: lis.data['diag'] and
                      float(lis.last_diag()['sim_time [s]']) > 3000.0, timeout=LONG_HANG_S)
    assert lis.data['modal'][-1] < 0.05 * 1.5
    assert lis.data['steady'][-1] == 0.0
    d = lis.last_diag()
    # OK at rest, unless this loaded test machine made the node fall behind real time
    assert d['regime'] == 'stable'
    assert d['level'] == 0 or (d['level'] == 1 and d['message'].startswith('behind')), d
    node.close()


@pytest.mark.parametrize('executor', EXECUTORS)
def test_bad_wind_rejected_node_keeps_publishing(ros_context, executor):
    node, lis, ex = make(ros_context, executor=executor, real_time_factor=10.0,
                         initial_wind_speed=30.0)
    assert spin_until(ex, lambda: lis.wind.get_subscription_count() > 0, timeout=HANG_S)
    for bad in (float('nan'), float('inf'), -5.0, 1e6):
        lis.send_wind(bad)
    assert spin_until(ex, lambda: node.rt.rejected == 4, timeout=HANG_S)
    assert node.rt.wind == 30.0  # the last valid wind is kept
    n = len(lis.data['modal'])
    spin_until(ex, lambda: len(lis.data['modal']) > n + 10, timeout=HANG_S)
    assert len(lis.data['modal']) > n + 10
    assert all(math.isfinite(v) for v in lis.data['modal'])
    lis.send_wind(36.0)
    assert spin_until(ex, lambda: node.rt.wind == 36.0, timeout=HANG_S)
    assert spin_until(ex, lambda: lis.data['diag'] and
                      lis.last_diag()['rejected_wind'] == '4', timeout=HANG_S)
    node.close()


@pytest.mark.parametrize('executor', EXECUTORS)
def test_parameters_refused_with_reason(ros_context, executor):
    from rclpy.parameter import Parameter

    node, lis, ex = make(ros_context, executor=executor)
    res = node.set_parameters([Parameter('real_time_factor', value=-1.0)])
    assert not res[0].successful and 'out of range' in res[0].reason.lower()
    res = node.set_parameters([Parameter('n_intervals', value=64)])
    assert not res[0].successful and 'read-only' in res[0].reason
    res = node.set_parameters([Parameter('real_time_factor', value=50.0)])
    assert res[0].successful and node.pacer.real_time_factor == 50.0
    n = len(lis.data['modal'])
    assert spin_until(ex, lambda: len(lis.data['modal']) > n + 3, timeout=HANG_S)
    node.close()


def test_bad_config_file_is_a_clear_error(ros_context, tmp_path):
    from rclpy.parameter import Parameter

    from bridge_sim.errors import BridgeSimError
    from bridge_sim.ros.node import make_node

    f = tmp_path / 'b.yaml'
    f.write_text('EbIb: -2.4e9\n')
    with pytest.raises(BridgeSimError, match=r'EbIb \[N m\^2\]'):
        make_node(ros_context, parameter_overrides=[Parameter('config_file', value=str(f))])


def _call(ex, client, req):
    assert client.wait_for_service(timeout_sec=HANG_S)
    fut = client.call_async(req)
    assert spin_until(ex, fut.done, timeout=HANG_S)
    return fut.result()


def _clock_stamps(lis) -> list[float]:
    return [c.clock.sec + 1e-9 * c.clock.nanosec for c in lis.data['clock']]


def _clock_span(lis) -> float:
    stamps = _clock_stamps(lis)
    return stamps[-1] - stamps[0] if stamps else 0.0


@pytest.mark.parametrize('executor', EXECUTORS)
def test_reset_pause_and_clock(ros_context, executor):
    from std_srvs.srv import SetBool, Trigger

    node, lis, ex = make(ros_context, executor=executor, real_time_factor=500.0,
                         initial_wind_speed=39.0, publish_clock=True, initial_amplitude=0.5)
    # past 300 bridge seconds, and the listener has heard /clock advance over 200 of them
    # (it hears /clock only once DDS has matched it: ~0.2 s of wall time idle, 100
    # bridge seconds at this factor, seconds under load, when a fixed 300 was too few)
    assert spin_until(ex, lambda: node.rt.sim_time_s > 300 and _clock_span(lis) > 200,
                      timeout=HANG_S)
    pause = lis.node.create_client(SetBool, '/bridge_sim/pause')
    reset = lis.node.create_client(Trigger, '/bridge_sim/reset')
    assert _call(ex, pause, SetBool.Request(data=True)).success
    t_paused, ticks = node.rt.sim_time_s, node.ticks
    assert spin_until(ex, lambda: node.ticks > ticks + 10, timeout=HANG_S)  # ten ticks paused
    assert node.rt.sim_time_s == t_paused
    # reset while paused: the deck is back at the initial condition exactly
    assert _call(ex, reset, Trigger.Request()).success
    assert node.rt.modal_amplitude() * 195.0 == pytest.approx(0.5, rel=1e-9)
    held = _clock_stamps(lis)[-1]
    assert _call(ex, pause, SetBool.Request(data=False)).success
    assert spin_until(ex, lambda: node.rt.sim_time_s > t_paused + 10 and
                      _clock_stamps(lis)[-1] > held, timeout=HANG_S)
    # /clock: epoch-anchored (viewers need 1990-2100), never going back (held while
    # paused, and a reset restarts the state, not the clock), advancing while running
    # (over 200 s before the pause, and again after it)
    stamps = _clock_stamps(lis)
    assert len(stamps) > 10 and np.all(np.diff(stamps) >= 0)
    assert stamps[-1] - stamps[0] > 200 and stamps[-1] > held
    assert 1.6e9 < stamps[0] < 4.1e9
    node.close()


def test_divergence_stops_and_waits_for_reset(ros_context):
    from std_srvs.srv import Trigger

    # a time step of 2 s (0.5 in the paper's units, 50x the default) at 45 m/s: past the
    # stability limit, so refused unless allow_coarse_time_step is set
    node, lis, ex = make(ros_context, real_time_factor=50.0, initial_wind_speed=45.0,
                         time_step=2.0, initial_amplitude=10.0, allow_coarse_time_step=True)
    assert spin_until(ex, lambda: node.rt.diverged, timeout=HANG_S)
    assert spin_until(ex, lambda: lis.data['diag'] and
                      lis.last_diag()['status'] == 'diverged', timeout=HANG_S)
    assert 'time step' in lis.last_diag()['error']
    n, ticks = len(lis.data['modal']), node.ticks
    assert spin_until(ex, lambda: node.ticks > ticks + 10, timeout=HANG_S)
    assert len(lis.data['modal']) == n  # no deck data in ten ticks while stopped, never NaN
    assert all(math.isfinite(v) for v in lis.data['modal'])
    reset = lis.node.create_client(Trigger, '/bridge_sim/reset')
    assert _call(ex, reset, Trigger.Request()).success
    assert not node.rt.diverged
    node.close()


def test_namespaced_nodes_do_not_interfere(ros_context):
    a, la, ex = make(ros_context, ns='/b1', initial_wind_speed=20.0, real_time_factor=100.0)
    b, lb, ex2 = make(ros_context, ns='/b2', initial_wind_speed=20.0, real_time_factor=100.0)
    for n in (b, lb.node):
        ex.add_node(n)
    assert spin_until(ex, lambda: la.wind.get_subscription_count() == 1, timeout=HANG_S)
    la.send_wind(39.0)
    assert spin_until(ex, lambda: a.rt.wind == 39.0, timeout=HANG_S)
    ticks = b.ticks  # b keeps running and publishing on its own wind
    n = len(lb.data['modal'])
    assert spin_until(ex, lambda: b.ticks > ticks + 10 and len(lb.data['modal']) > n,
                      timeout=HANG_S)
    assert b.rt.wind == 20.0
    assert la.data['modal'] and lb.data['modal']
    a.close()
    b.close()


@pytest.mark.parametrize('executor', EXECUTORS)
def test_processes_run_wind_flood_and_sigterm(subprocess_env, ros_context, executor):
    """The installed `bridge-sim run` and `bridge-sim wind` as processes; 1 kHz wind."""
    bindir = Path(sys.prefix) / 'bin'
    node = subprocess.Popen(
        [str(bindir / 'bridge-sim'), 'run', '--ros-args', '-p', 'real_time_factor:=20.0',
         '-p', 'publish_rate:=50.0', '-p', f'executor:={executor}'], env=subprocess_env,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wind = subprocess.Popen(
        [str(bindir / 'bridge-sim'), 'wind', 'constant', '37.5', '--rate', '1000',
         '--quiet'], env=subprocess_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    try:
        from rclpy.executors import SingleThreadedExecutor

        lis = BridgeListener(ros_context)
        ex = SingleThreadedExecutor(context=ros_context)
        ex.add_node(lis.node)
        assert spin_until(ex, lambda: lis.data['diag'] and
                          lis.last_diag()['wind_speed [m/s]'] == '37.5', timeout=HANG_S)
        # under the 1 kHz wind flood the node keeps publishing new states and rejects
        # nothing (the rate it sustains under the flood is a benchmark figure:
        # benchmarks/bench_node.py)
        n0 = len(lis.data['modal'])
        assert spin_until(ex, lambda: len(lis.data['modal']) > n0 + 50, timeout=HANG_S)
        assert lis.last_diag()['rejected_wind'] == '0'
    finally:
        wind.send_signal(signal.SIGINT)
        node.send_signal(signal.SIGTERM)
        out_node, _ = node.communicate(timeout=HANG_S)
        wind.communicate(timeout=HANG_S)
    assert node.returncode == 130, out_node  # the signal rule (docs/hardening.md)
    assert 'Traceback' not in out_node


def test_params_file_loads(ros_context, tmp_path):
    from bridge_sim.ros.node import make_node

    f = tmp_path / 'p.yaml'
    f.write_text((Path(__file__).parent.parent / 'bridge_sim' / 'config' / 'params.yaml')
                 .read_text().replace('publish_rate: 50.0', 'publish_rate: 25.0')
                 .replace('initial_wind_speed: 0.0', 'initial_wind_speed: 31.5'))
    node = make_node(ros_context, cli_args=['--ros-args', '--params-file', str(f)])
    assert node.rate == 25.0 and node.rt.wind == 31.5
    assert node.rt.msm.regime(node.rt.sim.u) == 'bistable'
    node.close()


def test_the_shipped_params_file_is_the_parameter_table(ros_context):
    """Issue 28.3: bridge_sim/config/params.yaml is generated from sim.config.PARAMETERS
    (`python -m bridge_sim.sim.config`), and a node given it holds every parameter at the
    table's default, of the table's type (the file once set time_step 0.04 where the
    default is 0, chosen from the bridge)."""
    from bridge_sim.ros.node import make_node
    from bridge_sim.sim.config import PARAMETERS, PARAMS_FILE, params_file_text

    assert PARAMS_FILE.read_text() == params_file_text(), \
        'params.yaml is out of date: regenerate it with `python -m bridge_sim.sim.config`'
    node = make_node(ros_context, cli_args=['--ros-args', '--params-file', str(PARAMS_FILE)])
    try:
        for name, p in PARAMETERS.items():
            value = node.get_parameter(name).value
            if isinstance(p.default, list):  # rclpy gives a double array as array('d')
                value = list(value)
            assert value == p.default and type(value) is type(p.default), (name, value)
        assert node.rt.step.note and 'chosen from the bridge' in node.rt.step.note
    finally:
        node.close()


def test_beyond_single_mode_theory_stops_the_prediction(ros_context):
    # 55 m/s is past the symmetric modes' Uc (51.5 and 54.2 m/s): the one-mode MSM no
    # longer describes the FD model, so msm/* pause and the node says why
    node, lis, ex = make(ros_context, real_time_factor=50.0, initial_wind_speed=55.0)
    assert spin_until(ex, lambda: len(lis.data['modal']) > 10, timeout=HANG_S)
    assert lis.data['msm'] == [] and lis.data['steady'] == []
    assert spin_until(ex, lambda: lis.data['diag'], timeout=HANG_S)
    d = lis.last_diag()
    assert d['regime'] == 'beyond single-mode theory' and d['level'] == 1
    lis.send_wind(39.0)
    assert spin_until(ex, lambda: lis.data['msm'], timeout=HANG_S)
    node.close()
