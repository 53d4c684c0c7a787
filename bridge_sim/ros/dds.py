"""DDS stays on this machine by construction, whatever started the process.

``loopback_environment()`` runs in every bridge_sim ROS process before ``rclpy.init``
(``lifecycle.RosSession`` calls it): run.sh, the venv's ``bridge-sim`` and colcon's
``bridge_node`` alike.

- Neither FASTRTPS_DEFAULT_PROFILES_FILE (the name Fast DDS 2.x, the one of Jazzy's
  wheels, reads) nor FASTDDS_DEFAULT_PROFILES_FILE (the name of Fast DDS 3.x) set: both
  are pointed at the shipped loopback profile (``bridge_sim/config/fastdds_localhost.xml``),
  and ROS_AUTOMATIC_DISCOVERY_RANGE, if unset, becomes LOCALHOST.
- One of them set: the other is given the same file, so whichever name the Fast DDS in
  use reads finds the file the user meant.
- Both set to different files: left alone.

Then ``reader_memory`` sets RMW_FASTRTPS_USE_QOS_FROM_XML=1 (unless set) when that same
profile is in force with its data_reader and data_writer profiles, so that they apply
(the readers' DYNAMIC history memory: docs/hardening.md), and ``loopback_discovery``
turns LOCALHOST into SYSTEM_DEFAULT only when the file Fast DDS reads holds the loopback
profile (see it): a variable that merely exists never opens
discovery. A profile of your own (another file) is used as it is: that is how a bridge
reaches other machines.
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: the participant profile of bridge_sim/config/fastdds_localhost.xml
LOOPBACK_PROFILE = 'bridge_sim_loopback'
#: the shipped profile file
PROFILE_FILE = Path(__file__).resolve().parent.parent / 'config' / 'fastdds_localhost.xml'
#: the profile variables: Fast DDS 2.x reads the first, 3.x the second
PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: rmw_fastrtps leaves the history memory policy (and publication mode) to the XML
#: profile only when this is '1'
QOS_FROM_XML = 'RMW_FASTRTPS_USE_QOS_FROM_XML'
#: the shipped file's default data_reader and data_writer profiles
ENDPOINT_PROFILES = ('bridge_sim_reader', 'bridge_sim_writer')


def loopback_environment(environ: MutableMapping[str, str] = os.environ) -> str:
    """Set the DDS environment as the module doc says, before rclpy.init; returns what
    was done: 'shipped profile', 'copied', 'left' (both set) plus the discovery outcome."""
    given = {v: environ.get(v, '') for v in PROFILE_VARS}
    if not any(given.values()):
        for v in PROFILE_VARS:
            environ[v] = str(PROFILE_FILE)
        environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        what = 'shipped profile'
    elif not all(given.values()):
        path = next(p for p in given.values() if p)
        for v in PROFILE_VARS:
            environ[v] = path
        what = 'copied'
    else:
        what = 'left'
    if reader_memory(environ):
        what += ', QoS from XML'
    if loopback_discovery(environ):
        what += ', LOCALHOST -> SYSTEM_DEFAULT'
    return what


def _has_loopback_profile(path: str | None, names=(LOOPBACK_PROFILE,)) -> bool:
    try:
        with open(path, encoding='utf-8') as fh:
            text = fh.read(100_000)
    except (OSError, TypeError, ValueError):
        return False
    return all(f'profile_name="{name}"' in text for name in names)


def _profile_in_force(environ: MutableMapping[str, str]) -> bool:
    """Every profile variable that is set names a file holding the loopback profile, and
    FASTRTPS_DEFAULT_PROFILES_FILE (what Fast DDS 2.14 reads) is one of them."""
    if environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return False
    paths = [environ.get(v) for v in PROFILE_VARS if environ.get(v)]
    return bool(environ.get(PROFILE_VARS[0])) and all(map(_has_loopback_profile, paths))


def reader_memory(environ: MutableMapping[str, str] = os.environ) -> bool:
    """With the shipped profile in force, set RMW_FASTRTPS_USE_QOS_FROM_XML=1 (before
    rclpy.init) unless the variable is set, and return True: rmw_fastrtps then takes the
    history memory policy from the profile's default data_reader (DYNAMIC: a taken
    sample's memory is freed) and data_writer (what rmw itself sets) instead of forcing
    PREALLOCATED_WITH_REALLOC, whose reader pool keeps every payload at its largest size
    for the topic's lifetime. A profile of the user's own, a copy of the shipped one
    without those two profiles (Fast DDS's own defaults would then apply: PREALLOCATED
    readers, which refuse every message longer than its type's bounded part), or the
    variable set (to anything): unchanged."""
    if QOS_FROM_XML in environ or not _profile_in_force(environ):
        return False
    if not _has_loopback_profile(environ.get(PROFILE_VARS[0]),
                                 (LOOPBACK_PROFILE, *ENDPOINT_PROFILES)):
        return False
    environ[QOS_FROM_XML] = '1'
    return True


def loopback_discovery(environ: MutableMapping[str, str] = os.environ) -> bool:
    """With the shipped loopback profile in force and ROS_AUTOMATIC_DISCOVERY_RANGE =
    LOCALHOST, set the range to SYSTEM_DEFAULT (before rclpy.init) and return True.

    Under LOCALHOST, rmw_fastrtps appends a UDPv4 transport with no interface allowlist
    (its send sockets bind 0.0.0.0 and each external address); the profile does
    LOCALHOST's job itself (unicast discovery, 127.0.0.1 as the initial peer, no
    multicast) on transports restricted to loopback, and rmw leaves those alone only
    under SYSTEM_DEFAULT. "In force" means every profile variable that is set names a
    file holding the profile, and FASTRTPS_DEFAULT_PROFILES_FILE (what Fast DDS 2.14
    reads) is one of them: FASTDDS_DEFAULT_PROFILES_FILE alone is ignored by Fast DDS
    2.x, so it opens nothing. Another RMW, another profile or another range: unchanged."""
    if environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() != 'LOCALHOST':
        return False
    if not _profile_in_force(environ):
        return False
    environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    return True
