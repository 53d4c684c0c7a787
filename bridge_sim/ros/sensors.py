"""ROS sink of the virtual accelerometers: one ``sensor_msgs/Imu`` topic per sensor.

Topic ``sensors/<name>/imu`` (namespace-relative), frame_id ``sensor_<name>`` (z up,
REP 103). A uniaxial vertical accelerometer: ``linear_acceleration.z`` carries the
reading [m/s^2] with gravity, as REP 145 asks (+9.80665 at rest on an upward z axis);
``include_gravity=False`` (the node's ``sensor_remove_gravity``) gives the dynamics
alone, as an AC-coupled structural sensor would. Covariances, REP 145:
orientation and angular velocity are not measured (element 0 = -1); the acceleration
covariance is diagonal with the reading's honest error variance (noise + unknown bias)
on zz, and x, y are not measured either: they are 0 with a variance of 1e6 (m/s^2)^2,
i.e. uninformative (REP 145 has no per-axis "absent" flag).

Each message is serialised once; the bytes are published and, if a recorder is given,
written to the bag with the same stamp (what is recorded is what went on the wire).
"""
from __future__ import annotations

import numpy as np
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

from bridge_sim.sim import topics as T
from msgs_adapter import ros_msgs as rm
from msgs_adapter.ros_msgs import STANDARD_GRAVITY

IMU_TYPE = T.PATTERNS[T.IMU]
UNMEASURED_VARIANCE = 1e6  # (m/s^2)^2


def imu_topic(name: str) -> str:
    return T.IMU.replace('*', name)


def imu_msg(stamp_ns: int, frame_id: str, accel_z: float, variance: float,
            include_gravity: bool = True) -> Imu:
    """One reading as an Imu message (pure; see the module docstring)."""
    m = Imu()
    m.header.stamp = rm.time_from_ns(stamp_ns)
    m.header.frame_id = frame_id
    m.orientation.w = 1.0
    m.orientation_covariance[0] = -1.0
    m.angular_velocity_covariance[0] = -1.0
    m.linear_acceleration.z = float(accel_z) + (STANDARD_GRAVITY if include_gravity else 0.0)
    cov = np.zeros(9)
    cov[0] = cov[4] = UNMEASURED_VARIANCE
    cov[8] = float(variance)
    m.linear_acceleration_covariance = cov
    return m


class ImuSink:
    """Publishes ``SensorBatch``es (``bridge_sim.sim.monitoring``) as Imu messages.

    node : an rclpy Node; names : the sensor names (topics are created for them);
    recorder : optional ``RecorderSink`` fed the same bytes. qos_depth must cover the
    samples of one tick at the highest real-time factor (rate x factor / publish_rate).
    """

    def __init__(self, node, names, *, qos_depth: int = 1000, recorder=None,
                 include_gravity: bool = True):
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(qos_depth),
                         reliability=ReliabilityPolicy.RELIABLE)
        self.names = tuple(names)
        self.topics = {n: imu_topic(n) for n in self.names}
        self._pubs = {n: node.create_publisher(Imu, t, qos) for n, t in self.topics.items()}
        self._full = {n: node.resolve_topic_name(t) for n, t in self.topics.items()}
        self.recorder = recorder
        if hasattr(recorder, 'declare'):  # the bag stores what each publisher offers
            for n, p in self._pubs.items():
                recorder.declare(self._full[n], IMU_TYPE, [p.qos_profile])
        self.include_gravity = include_gravity
        self.published = 0
        self._templates: dict = {}

    def matched(self) -> int:
        """How many of the topics have at least one subscriber matched."""
        return sum(1 for p in self._pubs.values() if p.get_subscription_count() > 0)

    def publish(self, batch, epoch_ns: int = 0) -> int:
        """Publish every sample of ``batch``; stamps are epoch_ns + round(t * 1e9).
        Returns the number of messages."""
        count = 0
        g = STANDARD_GRAVITY if self.include_gravity else 0.0
        # one message per sensor, reused: only the stamp and the reading change
        msgs = [self._template(name, batch.variance) for name in batch.names]
        for i, t in enumerate(batch.times_s):
            stamp = int(epoch_ns) + int(round(float(t) * 1e9))
            sec, nsec = divmod(stamp, 1_000_000_000)
            for k, name in enumerate(batch.names):
                msg = msgs[k]
                msg.header.stamp.sec = sec
                msg.header.stamp.nanosec = nsec
                msg.linear_acceleration.z = float(batch.accel[i, k]) + g
                cdr = serialize_message(msg)
                self._pubs[name].publish(cdr)
                if self.recorder is not None:
                    self.recorder.write(self._full[name], IMU_TYPE, cdr, stamp)
                count += 1
        self.published += count
        return count

    def _template(self, name, variance):
        key = (name, variance)
        msg = self._templates.get(key)
        if msg is None:
            msg = self._templates[key] = imu_msg(0, f'sensor_{name}', 0.0, variance)
        return msg

    def destroy(self, node) -> None:
        for p in self._pubs.values():
            node.destroy_publisher(p)
        self._pubs.clear()
