"""ROS sink of the virtual accelerometers: one ``sensor_msgs/Imu`` topic per sensor.

Topic ``sensors/<name>/imu`` (namespace-relative), frame_id ``[<ns>/]<frame>/sensor_<name>``
(``imu_frame``: the node's ``frame_id`` and namespace, z up, REP 103), and its pose in the
deck frame on ``sensors/<name>/transform`` (geometry_msgs/TransformStamped, reliable,
transient local, depth 1: parent the deck frame, child the Imu frame, translation
x = the station [m from the left tower], identity rotation; the pose at rest: the
sensor rides on the deck, its motion is the reading). tf2_msgs, which /tf_static
needs, has no pip wheel (docs/ros-conventions.md).

A uniaxial vertical accelerometer: ``linear_acceleration.z`` carries the reading
[m/s^2] with gravity, as REP 145 asks (+9.80665 at rest on an upward z axis);
``include_gravity=False`` (the node's ``sensor_remove_gravity``) gives the dynamics
alone, as an AC-coupled structural sensor would. Covariances, REP 145:
orientation and angular velocity are not measured (element 0 = -1); the acceleration
covariance is diagonal with the reading's honest error variance (noise + unknown bias)
on zz, and x, y are not measured either: they are 0 with a variance of 1e6 (m/s^2)^2,
i.e. uninformative (REP 145 has no per-axis "absent" flag).

Each message's bytes are made once (``cdr.imu_batch``, a sensor's whole batch at a time);
they are published and, if a recorder is given, written to the bag with the same stamp
(what is recorded is what went on the wire).
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu

from bridge_sim.ros import cdr
from bridge_sim.sim import topics as T
from msgs_adapter import ros_msgs as rm
from msgs_adapter.ros_msgs import STANDARD_GRAVITY

IMU_TYPE = T.PATTERNS[T.IMU]
POSE_TYPE = T.PATTERNS[T.SENSOR_POSE]
UNMEASURED_VARIANCE = 1e6  # (m/s^2)^2


def imu_topic(name: str) -> str:
    return T.IMU.replace('*', name)


def imu_frame(frame_id: str, namespace: str, name: str) -> str:
    """The Imu frame of sensor ``name``: ``<frame_id>/sensor_<name>``, after the node's
    namespace without its leading slash (``/b1``, ``bridge`` -> ``b1/bridge/sensor_mid``),
    so two namespaced bridges never share a sensor frame."""
    ns = namespace.strip('/')
    return f'{ns}/{frame_id}/sensor_{name}' if ns else f'{frame_id}/sensor_{name}'


def pose_msg(stamp_ns: int, parent: str, child: str, x_m: float) -> TransformStamped:
    """A sensor's rest pose in the deck frame: ``x_m`` along the span, z up (pure)."""
    m = TransformStamped()
    m.header.stamp = rm.time_from_ns(stamp_ns)
    m.header.frame_id = parent
    m.child_frame_id = child
    m.transform.translation.x = float(x_m)
    m.transform.rotation.w = 1.0
    return m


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
                 include_gravity: bool = True, frame_id: str = 'bridge', stations=()):
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(qos_depth),
                         reliability=ReliabilityPolicy.RELIABLE)
        self.names = tuple(names)
        self.topics = {n: imu_topic(n) for n in self.names}
        self.frames = {n: imu_frame(frame_id, node.get_namespace(), n) for n in self.names}
        self._pubs = {n: node.create_publisher(Imu, t, qos) for n, t in self.topics.items()}
        self._full = {n: node.resolve_topic_name(t) for n, t in self.topics.items()}
        # stations (``Station``s: name, s_m): their poses, sent with the first samples
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._poses = {st.name: (node.create_publisher(
            TransformStamped, T.SENSOR_POSE.replace('*', st.name),
            latched), st.s_m) for st in stations if st.name in self.frames}
        self._pose_full = {n: p.topic_name for n, (p, _) in self._poses.items()}
        self._poses_sent = False
        self.frame_id = frame_id
        self.recorder = recorder
        if hasattr(recorder, 'declare'):  # the bag stores what each publisher offers
            for n, p in self._pubs.items():
                recorder.declare(self._full[n], IMU_TYPE, [p.qos_profile])
            for n, (p, _) in self._poses.items():
                recorder.declare(self._pose_full[n], POSE_TYPE, [p.qos_profile])
        for topic in self._pose_full.values() if hasattr(recorder, 'latch') else ():
            recorder.latch(topic)  # a late Foxglove client gets the poses too
        self.include_gravity = include_gravity
        self.published = 0

    def matched(self) -> int:
        """How many of the topics have at least one subscriber matched."""
        return sum(1 for p in self._pubs.values() if p.get_subscription_count() > 0)

    def publish(self, batch, epoch_ns: int = 0) -> int:
        """Publish every sample of ``batch``; stamps are epoch_ns + round(t * 1e9).
        Returns the number of messages.

        The bytes of a batch are built at once per sensor (``cdr.imu_batch``: the
        sensor's fixed message with each sample's stamp and z written in by numpy), so
        what is left per message is the publication itself: at factor 50 with three
        100 Hz sensors that is 15 000 a second, where rclpy's serialize_message of a
        reused message cost 10-40 us each (benchmarks/bench_node.py --sensors)."""
        m = len(batch.times_s)
        if not m:
            return 0
        if not self._poses_sent:
            self._publish_poses(int(epoch_ns) + int(round(float(batch.times_s[0]) * 1e9)))
        g = STANDARD_GRAVITY if self.include_gravity else 0.0
        # round half to even, as round() of each float did; int64 holds epoch stamps
        stamps = int(epoch_ns) + np.rint(np.asarray(batch.times_s, dtype=float) * 1e9
                                         ).astype(np.int64)
        fixed = self._fixed(batch.variance)
        accel = np.asarray(batch.accel, dtype=float)
        rows = []
        for k, name in enumerate(batch.names):
            b = cdr.imu_batch(stamps, accel[:, k] + g, self.frames[name], fixed)
            size, blob = b.shape[1], b.tobytes()
            rows.append([blob[i:i + size] for i in range(0, m * size, size)])
        pubs = [self._pubs[name].publish for name in batch.names]
        topics = [self._full[name] for name in batch.names]
        write = self.recorder.write if self.recorder is not None else None
        # in time order, every sensor's sample of an instant together (as recorded)
        if write is None:
            for i in range(m):
                for k, pub in enumerate(pubs):
                    pub(rows[k][i])
        else:
            for i, stamp in enumerate(stamps.tolist()):
                for k, pub in enumerate(pubs):
                    data = rows[k][i]
                    pub(data)
                    write(topics[k], IMU_TYPE, data, stamp)
        count = m * len(pubs)
        self.published += count
        return count

    def publish_all(self, batches, epoch_ns: int = 0) -> int:
        """Publish the batches of one tick (``sim.loop.Samples``) as one batch where they
        follow each other with the same sensors and variance: a tick's advance comes in
        chunks (the lock-in sampling's), and each batch has a fixed cost."""
        count = 0
        run: list = []
        for batch in batches:
            if run and (batch.names != run[0].names or batch.variance != run[0].variance):
                count += self.publish(_joined(run), epoch_ns)
                run = []
            run.append(batch)
        if run:
            count += self.publish(_joined(run), epoch_ns)
        return count

    def _publish_poses(self, stamp_ns: int) -> None:
        """Each sensor's pose once (latched), stamped with its first sample."""
        self._poses_sent = True
        for name, (pub, x_m) in self._poses.items():
            cdr = serialize_message(pose_msg(stamp_ns, self.frame_id, self.frames[name], x_m))
            pub.publish(cdr)
            if self.recorder is not None:
                self.recorder.write(self._pose_full[name], POSE_TYPE, cdr, stamp_ns)

    @staticmethod
    def _fixed(variance) -> tuple:
        """The doubles of every message but z (``cdr.imu_fixed``; ``imu_msg``'s)."""
        return cdr.imu_fixed(float(variance), UNMEASURED_VARIANCE)

    def destroy(self, node) -> None:
        for p in [*self._pubs.values(), *(p for p, _ in self._poses.values())]:
            node.destroy_publisher(p)
        self._pubs.clear()
        self._poses.clear()


def _joined(batches):
    """One ``SensorBatch`` of consecutive batches of the same sensors and variance."""
    if len(batches) == 1:
        return batches[0]
    from bridge_sim.sim.monitoring import SensorBatch

    b = batches[0]
    return SensorBatch(np.concatenate([x.times_s for x in batches]),
                       np.concatenate([x.accel for x in batches]), b.names, b.variance)
