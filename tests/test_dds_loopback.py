"""DDS on loopback by construction (issue 29.2): the node points Fast DDS at the shipped
loopback profile when none is set, through every entry point (run.sh, the venv's
bridge-sim here; colcon's bridge_node in test_package_manifest), sets both variable
names, and never opens discovery because a variable exists. Checked with `ss` on the
real process."""
import shutil
import sys
from pathlib import Path

import pytest

from support.ros import DDS_VARS, sockets_of_running

REPO = Path(__file__).resolve().parent.parent
PROFILE = REPO / 'bridge_sim' / 'config' / 'fastdds_localhost.xml'


def test_loopback_environment_fills_in_what_is_missing_and_keeps_a_users_profile(tmp_path):
    from bridge_sim.ros.dds import PROFILE_FILE, loopback_environment

    assert PROFILE_FILE == PROFILE
    mine = tmp_path / 'mine.xml'
    mine.write_text('<dds/>')
    env = {}
    loopback_environment(env)  # nothing set: the shipped profile under both names
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE),
                   'FASTDDS_DEFAULT_PROFILES_FILE': str(PROFILE),
                   'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                   'RMW_FASTRTPS_USE_QOS_FROM_XML': '1'}  # its readers' memory policy
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}  # asked for: kept, profile in force
    loopback_environment(env)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE)
    assert env['RMW_FASTRTPS_USE_QOS_FROM_XML'] == '1'
    env = {'RMW_FASTRTPS_USE_QOS_FROM_XML': '0'}  # the variable set: kept as it is
    loopback_environment(env)
    assert env['RMW_FASTRTPS_USE_QOS_FROM_XML'] == '0'
    # a copy of the shipped profile without its reader and writer profiles: rmw's QoS
    # (under the variable Fast DDS's own defaults would apply: PREALLOCATED readers)
    bare = tmp_path / 'loopback_only.xml'
    text = PROFILE.read_text()
    bare.write_text(text[:text.index('<data_writer')] + '</profiles></dds>')
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(bare),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    loopback_environment(env)
    assert 'RMW_FASTRTPS_USE_QOS_FROM_XML' not in env
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'  # still loopback
    # FASTDDS_ alone (what Fast DDS 2.14 ignores): copied to FASTRTPS_, so it is read
    env = {'FASTDDS_DEFAULT_PROFILES_FILE': str(PROFILE),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    loopback_environment(env)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(PROFILE)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    # a profile of the user's own: used as it is, LOCALHOST left to rmw
    env = {'FASTDDS_DEFAULT_PROFILES_FILE': str(mine),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    loopback_environment(env)
    assert env == {'FASTDDS_DEFAULT_PROFILES_FILE': str(mine),
                   'FASTRTPS_DEFAULT_PROFILES_FILE': str(mine),
                   'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}  # its QoS: rmw's way
    # both set, different: left alone, and the one Fast DDS 2.x reads decides
    env = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(mine),
           'FASTDDS_DEFAULT_PROFILES_FILE': str(PROFILE),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    loopback_environment(env)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == str(mine)
    assert 'RMW_FASTRTPS_USE_QOS_FROM_XML' not in env


def bare_env(subprocess_env) -> dict:
    """The caller's environment with none of the DDS variables (a plain shell)."""
    return {k: v for k, v in subprocess_env.items() if k not in DDS_VARS}


ENTRY_POINTS = {
    'venv bridge-sim': lambda: [str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'run'],
    'venv bridge_node': lambda: [str(Path(sys.prefix) / 'bin' / 'bridge_node')],
    'run.sh': lambda: [str(REPO / 'run.sh'), 'bridge-sim', 'run'],
}


@pytest.mark.slow
@pytest.mark.parametrize('entry', list(ENTRY_POINTS))
def test_every_socket_is_on_loopback_with_no_dds_variable_set(entry, subprocess_env):
    if shutil.which('ss') is None:
        pytest.skip('ss (iproute2) is not installed')
    env = bare_env(subprocess_env)
    if entry == 'run.sh' and Path(sys.prefix).resolve() != (REPO / '.venv').resolve():
        pytest.skip('run.sh would build its own .venv: these tests run in another one')
    socks, rc, err = sockets_of_running(ENTRY_POINTS[entry](), env)
    assert len(socks) >= 3, (socks, err[-2000:])  # discovery and data at least
    off = [s for s in socks if not s[1].startswith('127.0.0.1:')]
    assert not off, f'{entry}: sockets off loopback: {off} (all: {socks})'
    assert 'Traceback' not in err, err[-2000:]


def test_fastdds_variable_alone_does_not_open_discovery(subprocess_env):
    """FASTDDS_DEFAULT_PROFILES_FILE alone, under LOCALHOST: before, the node switched to
    SYSTEM_DEFAULT while Fast DDS 2.14 ignored the file (multicast on eth0)."""
    if shutil.which('ss') is None:
        pytest.skip('ss (iproute2) is not installed')
    env = dict(bare_env(subprocess_env), FASTDDS_DEFAULT_PROFILES_FILE=str(PROFILE),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    socks, rc, err = sockets_of_running(
        [str(Path(sys.prefix) / 'bin' / 'bridge-sim'), 'run'], env)
    assert len(socks) >= 3, (socks, err[-2000:])
    off = [s for s in socks if not s[1].startswith('127.0.0.1:')]
    assert not off, f'sockets off loopback: {off} (all: {socks})'
