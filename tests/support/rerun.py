"""Helpers shared by the Rerun test modules (test_rerun_*.py).

No mocks: the FD model and the MSM amplitude equation produce the frames, RerunSink writes
real .rrd files, the `rerun` CLI from this environment verifies them (`rerun rrd verify`)
and Rerun's own reader (rerun.chunk.RrdReader) reads them back. Recordings are real MCAP
bags written by msgs_adapter.mcap.BagWriter from real rclpy messages.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

from bridge_sim.sim.frame import Diag, Event, Frame
from bridge_sim.sim.runtime import BridgeRuntime, RuntimeConfig, run_profile

RERUN = Path(sys.prefix) / 'bin' / 'rerun'
T0 = 1_767_225_600_000_000_000  # 2026-01-01T00:00:00Z, an epoch anchor like the node's
PER_FRAME_ENTITIES = ('/bridge/deck', '/bridge/cable', '/series/wind', '/series/amplitude',
                      '/series/displacement', '/bifurcation/operating_point')
STATIC_ENTITIES = ('/bridge', '/bridge/towers', '/bridge/rest', '/bifurcation/axes',
                   '/bifurcation/branches/stable', '/bifurcation/branches/unstable',
                   '/bifurcation/markers')




def simulate(params, msm, n_frames: int, *, steps_per_frame: int = 2, U0=33.0, U1=36.0,
             a0_m: float = 0.5):
    """Frames and events as the node builds them (SI, epoch-anchored stamps).

    The wind ramps from U0 to U1 [m/s] (crossing Uc = 34.2 m/s with the defaults, so
    there is a regime change); the FD model (N = 128, dt = 0.01) and the MSM amplitude
    equation advance side by side from a0_m on the critical mode.
    """
    rt = BridgeRuntime(params, RuntimeConfig(n_intervals=128, time_step=0.01 / params.Omega,
                                             initial_amplitude=a0_m, initial_wind_speed=U0))
    assert rt.msm.mode.label == msm.mode.label
    span_s = n_frames * steps_per_frame * rt.time_step

    def wind(t):
        return U0 + (U1 - U0) * min(1.0, t / span_s)

    return list(run_profile(rt, wind, steps_per_frame=steps_per_frame, epoch_ns=T0,
                            frames=n_frames))


def frames_of(items):
    return [f for f in items if isinstance(f, Frame)]


def feed(sink, items):
    for it in items:
        (sink.frame if isinstance(it, Frame) else sink.event)(it)


def verify(path: Path) -> None:
    out = subprocess.run([str(RERUN), 'rrd', 'verify', str(path)], capture_output=True,
                         text=True, timeout=60, env=dict(os.environ, RERUN_ANALYTICS='0'))
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'verified without error' in out.stdout + out.stderr


def read_rrd(path: Path) -> dict:
    """{entity: {'rows': temporal rows, 'static': bool, 'sim_time': [ns], 'cols': {...}}}."""
    from rerun.chunk import RrdReader

    out: dict = {}
    for c in RrdReader(path).store().stream():
        e = out.setdefault(str(c.entity_path),
                           {'rows': 0, 'static': False, 'sim_time': [], 'cols': {}})
        rb = c.to_record_batch()
        if c.is_static:
            e['static'] = True
            for name in rb.schema.names:
                e['cols'].setdefault('static:' + name, []).extend(rb.column(name).to_pylist())
            continue
        e['rows'] += c.num_rows
        if 'sim_time' in rb.schema.names:
            col = rb.column('sim_time')
            e['sim_time'] += [int(v) for v in col.cast('int64').to_pylist()]
        for name in rb.schema.names:
            if ':' in name:
                e['cols'].setdefault(name, []).extend(rb.column(name).to_pylist())
    for e in out.values():  # chunks need not come in time order
        if e['sim_time']:
            order = np.argsort(e['sim_time'], kind='stable')
            e['sim_time'] = [e['sim_time'][i] for i in order]
            e['cols'] = {k: ([v[i] for i in order] if len(v) == len(order) else v)
                         for k, v in e['cols'].items()}
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def listening(port: int) -> set[str]:
    """Local addresses listening on TCP ``port`` (from /proc/net/tcp and tcp6)."""
    found = set()
    for name in ('/proc/net/tcp', '/proc/net/tcp6'):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(':')
            if state == '0A' and int(p, 16) == port:  # 0A = LISTEN
                found.add(addr)
    return found


def node_messages(items, *, ns='/', order='node', wind_topic=False, diag_every=10,
                  offset=0.0, level_of=lambda f: 'ok', fmt=repr):
    """The node's messages for ``items`` as RecordedMessage objects (real CDR bytes).

    order 'node': displacement, points, modal, msm, steady, clock, then diagnostics every
    ``diag_every`` ticks and on regime changes (as bridge_sim.ros.node publishes them);
    'reversed': the scalars and clock first, then the deck. ``offset`` adds to values.
    ``fmt`` writes the diagnostics' numbers: repr (the node's writer) or e.g.
    ``lambda v: f'{v:.6g}'`` (recordings made before it).
    """
    from rclpy.serialization import serialize_message

    from bridge_sim.sim import topics
    from msgs_adapter import ros_msgs as rm
    from msgs_adapter.mcap import RecordedMessage

    def rec(topic, msg, t):
        name = topics.resolve(topic, ns)
        return RecordedMessage(name, topics.TYPES[topic], t, t, serialize_message(msg))

    out, k, regime = [], 0, None
    wall = T0 + 5_000_000_000
    for it in items:
        if isinstance(it, Event):
            continue
        f = it
        wall += 20_000_000
        deck = [rec(topics.DISPLACEMENT, rm.displacement_msg(f.z_m + offset), wall),
                rec(topics.POINTS, rm.points_msg(f.x_m, f.z_m + offset, f.stamp_ns, 'deck'),
                    wall + 1)]
        scal = [rec(topics.MODAL_AMPLITUDE, rm.float64(f.modal_amplitude_m + offset), wall + 2),
                rec(topics.MSM_AMPLITUDE, rm.float64(f.msm_amplitude_m + offset), wall + 3),
                rec(topics.MSM_STEADY, rm.float64(f.steady_amplitude_m + offset), wall + 4),
                rec(topics.CLOCK, rm.clock_msg(f.stamp_ns), wall + 5)]
        if wind_topic:
            scal.insert(0, rec(topics.WIND, rm.float64(f.wind_speed + offset), wall - 7))
        out += deck + scal if order == 'node' else scal + deck
        if k % diag_every == 0 or f.regime != regime:
            level = level_of(f)
            vals = {Diag.REGIME: str(f.regime), Diag.WIND: fmt(f.wind_speed + offset),
                    Diag.SIM_TIME: fmt(f.sim_time_s), Diag.UC: fmt(34.1907)}
            name = f'bridge_sim: {ns.rstrip("/")}/bridge_sim'
            out.append(rec(topics.DIAGNOSTICS,
                           rm.diagnostics_msg(f.stamp_ns, name, name, level,
                                              f'{f.regime} at {f.wind_speed:.2f} m/s', vals),
                           wall + 6))
            regime = f.regime
        k += 1
    return out




def gone(pid: int) -> bool:
    """True if ``pid`` no longer runs (absent, or a zombie waiting for its reaper)."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ('Z', 'X')
