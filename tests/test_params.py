"""Parameter validation, YAML loading and the dimensionless groups (paper Sec. 2, 6)."""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bridge_sim.io.bridge import load_params
from bridge_sim.physics.model.bridge import Bridge
from bridge_sim.physics.model.params import BridgeParams, ParameterError


def test_case_study_yaml_equals_defaults():
    assert BridgeParams.case_study() == BridgeParams()


def test_dimensionless_groups_against_paper():
    p = BridgeParams()
    # The paper prints rho2 = 0.023997 and Lambda2 = 1161.79; its own dimensional inputs
    # give 0.024095 and 1160.55 (0.4 % and 0.1 % away: the paper rounded something it
    # does not state). We assert what the equations give, and that the paper's values
    # are within 0.5 % of them.
    assert p.rho2 == pytest.approx(2.4e9 / (p.T0 * 195.0**2), rel=1e-12)
    assert p.rho2 == pytest.approx(0.023997, rel=5e-3)
    assert p.Lambda2 == pytest.approx(1161.79, rel=5e-3)
    # b_i: paper -0.386264, -54.5443, 4978.17; ours agree to 5.5e-4 relative (b1) and
    # 1e-5 (b3, b5): the same unstated rounding as rho2. Tolerance 1e-3.
    assert p.b1 == pytest.approx(-0.386264, rel=1e-3)
    assert p.b3 == pytest.approx(-54.5443, rel=1e-3)
    assert p.b5 == pytest.approx(4978.17, rel=1e-3)
    # eta_b 0.0011, eta_c 0.000056 printed to 2 significant digits
    assert round(p.eta_b_nd, 4) == 0.0011
    assert round(p.eta_c_nd, 6) == pytest.approx(0.000055, abs=1.5e-6)
    # ce: the dimensional inputs give 0.2263; the paper prints 0.223, the sum of its
    # rounded Appendix A values 0.20 + 0.023. Documented inconsistency (1.5 %).
    assert p.ce_nd == pytest.approx(0.2263, abs=1e-4)
    assert p.ce_nd == pytest.approx(0.223, rel=0.02)


def test_derived_dimensional_quantities():
    p = BridgeParams()
    m = 917.86 + 177.6
    assert p.T0 == pytest.approx(m * 9.81 * 195.0**2 / (8 * 19.5), rel=1e-12)
    assert p.k == pytest.approx(8 * 19.5 / 195.0**2, rel=1e-12)
    assert p.Omega == pytest.approx(math.sqrt(p.T0 / m) / 195.0, rel=1e-12)
    assert p.U_from_u(p.u_from_U(34.13)) == pytest.approx(34.13, rel=1e-14)


@pytest.mark.parametrize(
    'field, value, match',
    [
        ('EbIb', -1.0, r'EbIb \[N m\^2\]'),
        ('EcAc', 0.0, r'EcAc \[N\]'),
        ('span', 0.0, r'span \[m\]'),
        ('mb', float('nan'), r'mb \[kg/m\] must be finite'),
        ('sag', 40.0, 'Irvine'),
        ('air_density', 1250.0, r'air_density \[kg/m\^3\].*unit'),
        ('eta_b', -0.1, r'eta_b \[s\]'),
        ('g', 'x', r'g \[m/s\^2\] must be a number'),
    ],
)
def test_bad_parameters_name_field_and_unit(field, value, match):
    with pytest.raises(ParameterError, match=match):
        BridgeParams(**{field: value})


def test_yaml_unknown_key_and_units(tmp_path):
    f = tmp_path / 'b.yaml'
    f.write_text('bridge:\n  span: 195.0\n  spann: 3\n')
    with pytest.raises(ParameterError, match='unknown parameter.*spann'):
        load_params(f)
    f.write_text('span: 195 m\n')
    with pytest.raises(ParameterError, match=r'span \[m\] must be a plain number'):
        load_params(f)
    f.write_text('span: [1, 2\n')
    with pytest.raises(ParameterError, match='not valid YAML'):
        load_params(f)
    with pytest.raises(ParameterError, match='cannot read bridge file'):
        load_params(tmp_path / 'missing.yaml')
    # issue 12.6: a file with only some fields is refused, naming every missing one
    f.write_text('span: 200.0\nsag: 20.0\n')
    with pytest.raises(ParameterError, match='missing parameter.*EbIb.*g;') as exc:
        load_params(f)
    missing = str(exc.value).split('missing parameter(s) ')[1].split(';')[0].split(', ')
    assert set(missing) == set(BridgeParams.field_units()) - {'span', 'sag'}
    full = '\n'.join(f'{k}: {v!r}' for k, v in BridgeParams().inputs().items())
    f.write_text(full.replace('span: 195.0', 'span: 200.0').replace('sag: 19.5', 'sag: 20.0'))
    p = load_params(f)
    assert p.span == 200.0 and p.sag == 20.0 and p.mb == BridgeParams().mb


def _alias_bomb(levels=9, width=9):
    lines = ['a0: &a0 [' + ', '.join(['"xxxxxxxx"'] * width) + ']']
    for i in range(1, levels + 1):
        lines.append(f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * width) + ']')
    return '\n'.join(lines) + '\n'


@pytest.mark.parametrize('content, match', [
    (_alias_bomb().encode(), 'aliases'),  # issue 12.7: 9^9 strings if expanded
    (bytes(range(256)) * 2, 'binary'),
    ('span: 195\nname: caf\xe9\n'.encode('latin-1'), 'not UTF-8'),
    (b'span: [' * 5000, 'not valid YAML|nested'),
    (b'# pad\n' * 20000, 'bytes, more than the 65536'),
    (('span: ' + 'x' * 100000 + '\n').encode(), 'bytes, more than the 65536'),
    (('spann' * 190 + ': 1\n').encode(), 'unknown parameter'),
    (b'[1, 2, 3]', 'expected a mapping'),
])
def test_hostile_bridge_files_give_short_errors(tmp_path, content, match):
    f = tmp_path / 'h.yaml'
    f.write_bytes(content)
    with pytest.raises(ParameterError, match=match) as exc:
        load_params(f)
    # bounded echo: a one-line message, never the file's content (12.7's 322 MB)
    assert len(str(exc.value)) < 600 and '\n' not in str(exc.value)


@pytest.mark.parametrize('changes', [
    {'span': 1e-300, 'sag': 1e-301}, {'mb': 1e-300, 'mc': 1e-300}, {'span': 1e-3, 'sag': 1e-4},
    {'EbIb': 1e-300}, {'EcAc': 1e-300}, {'mb': 1e-200, 'mc': 1e-200, 'EbIb': 1e16},
])
def test_tiny_span_or_mass_is_a_parameter_error(changes):
    # issue 12.5: these used to reach the mode solver (ZeroDivisionError, overflow)
    with pytest.raises(ParameterError, match='outside the range|non-finite'):
        BridgeParams().replace(**changes)


def test_dimensionless_file_and_its_errors(tmp_path):
    from bridge_sim.io.bridge import paper_groups
    from bridge_sim.physics.model.dimensionless import DimensionlessParams

    p = paper_groups()
    assert isinstance(p, DimensionlessParams) and isinstance(p, Bridge)
    assert (p.rho2, p.Lambda2, p.ce_nd, p.b5) == (0.023997, 1161.79, 0.223, 4978.17)
    assert p.U_from_u(p.u_from_U(34.13)) == pytest.approx(34.13, rel=1e-14)
    text = (Path(__file__).parent.parent / 'bridge_sim' / 'config'
            / 'paper_dimensionless.yaml').read_text()
    f = tmp_path / 'd.yaml'
    f.write_text(text.replace('  b5: 4978.17', ''))
    with pytest.raises(ParameterError, match='dimensionless is missing b5'):
        load_params(f)
    f.write_text(text.replace('rho2: 0.023997', 'rho2: -1'))
    with pytest.raises(ParameterError, match=r'dimensionless.rho2'):
        load_params(f)
    f.write_text(text + 'extra: 1\n')
    with pytest.raises(ParameterError, match='unknown top-level'):
        load_params(f)


@pytest.mark.slow
def test_physics_imports_without_ros_mcap_rerun():
    """Every module of the physics, sim and analysis layers imports and runs with rclpy, mcap and
    rerun absent."""
    code = (
        'import sys\n'
        "for m in ('rclpy', 'mcap', 'mcap_ros2', 'rerun', 'rosbags', 'std_msgs'):\n"
        '    sys.modules[m] = None\n'
        'import importlib, pkgutil\n'
        'import bridge_sim.physics as ph, bridge_sim.sim as sm, bridge_sim.analysis as an\n'
        'n = 0\n'
        'for pkg in (ph, sm, an):\n'
        '    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):\n'
        '        importlib.import_module(info.name); n += 1\n'
        'assert n > 30, n\n'
        'from bridge_sim.physics.fd import simulation as fd\n'
        'from bridge_sim.physics.model.params import BridgeParams\n'
        'from bridge_sim.physics.model.msm import critical_mode\n'
        'from bridge_sim.sim.runtime import BridgeRuntime\n'
        'p = BridgeParams.case_study(); c = critical_mode(p)\n'
        'BridgeRuntime(p)\n'
        's = fd.FDSimulation(p, 16, 0.01); s.set_mode(c.mode, 0.01); s.advance(10)\n'
        "print('ok', round(c.Uc, 2))\n"
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('ok 34.19')


def test_both_bridge_descriptions_satisfy_the_bridge_protocol():
    """issue 20: one bridge-parameter protocol (physics.model.bridge.Bridge) instead of
    is_dimensionless flags; both classes give every member, and damping_si tells what
    each can say in SI (the groups carry no units for it: NaN)."""
    from bridge_sim.physics.model.dimensionless import DimensionlessParams  # noqa: F401

    si = BridgeParams()
    nd = load_params(Path(__file__).resolve().parents[1]
                     / 'bridge_sim/config/paper_dimensionless.yaml')
    for p in (si, nd):
        assert isinstance(p, Bridge)
        assert math.isclose(p.U_from_u(p.u_from_U(30.0)), 30.0, rel_tol=1e-12)  # round-off
    assert si.damping_si()['eta_b'] == si.eta_b
    assert all(math.isnan(v) for v in nd.damping_si().values())
    assert 'rho2' in nd.field_units() and 'EbIb' in si.field_units()
    assert not hasattr(si, 'is_dimensionless') and not hasattr(nd, 'is_dimensionless')
