"""What a peer sends can fail to decode or be absurd: it must never stop a node.

``PeerGuard`` wraps every callback that decodes, parses or computes on outside data
(subscriptions, services, parameter sets, the WebSocket): an exception becomes a counted
warning, rate-limited per source (the first one at once, then at most one every
``period_s`` with the count so far), and the callback returns its fallback. What rclpy
itself decodes before a callback runs (a /clock message of a use_sim_time node, a
parameter-service request) fails inside ``executor.spin_once``: ``lifecycle.spin_once``
hands that exception to ``executor_failure`` while the context is still valid.

    guard = PeerGuard(node.get_logger())
    node.create_subscription(Float64, 'wind/speed', guard.wrap('wind/speed', on_wind),
                             qos, raw=True)
    guard.total, guard.counts, guard.last      # for /diagnostics

A raw subscription's callback can be given ``max_bytes``: a message larger than its type
can sensibly be (``MAX_BYTES``) is refused before the callback sees it (nothing decoded,
recorded or kept), counted and warned about like an undecodable one. What the CDR itself
declares (a sequence or string length beyond the payload) is checked by the decoder:
rclpy's deserializer, or ``msgs_adapter.ros_msgs``' in-place readers, which check every
length against the bytes there are before reading.

A signal's KeyboardInterrupt and rclpy's ExternalShutdownException pass through. What is
raised once ``alive()`` is false (the context shutting down: a publish that fails then
is the shutdown, not a peer) is neither counted nor raised: the callback returns
quietly (rclpy's C++ EventsExecutor logged an exception out of a timer as FATAL with
its traceback, seen at Ctrl-C), and the spin ends on the shut-down context.
"""
from __future__ import annotations

import time
from collections.abc import Callable

#: the quiet time of one source's warning [s]
WARN_PERIOD_S = 5.0
#: characters of an exception text kept (a hostile payload can be echoed in it)
TEXT_LIMIT = 200
#: the largest CDR a subscribed message may be [bytes], by type: a Float64 is 12 bytes; an
#: Imu about 330 plus its frame id (a ROS name: at most a few hundred characters)
MAX_BYTES = {'std_msgs/msg/Float64': 64, 'sensor_msgs/msg/Imu': 4096}
#: wind/speed messages a node's subscription holds until its executor takes them: 10 s of
#: a 20 Hz wind publisher. It was 50: an executor seconds behind (a peer's flood of big
#: parameter requests, before SERVICE_DEPTH) lost the oldest winds while it caught up.
#: Not more: DDS holds up to this many of the longest messages a writer sends (an rclpy
#: writer cannot send a Float64 longer than 12 bytes, another DDS stack's can)
WIND_DEPTH = 200


class OversizeError(ValueError):
    """A peer's message larger than its type can sensibly be."""


def describe(exc: BaseException) -> str:
    """One bounded line naming the exception: type and first line of its text, control
    characters shown escaped (a peer's bytes cannot forge a log line)."""
    text = str(exc).strip().splitlines()
    first = text[0] if text else ''
    first = first.encode('unicode_escape', 'backslashreplace').decode('ascii')
    if len(first) > TEXT_LIMIT:
        first = first[:TEXT_LIMIT] + '...'
    return f'{type(exc).__name__}: {first}' if first else type(exc).__name__


def _passes(exc: BaseException) -> bool:
    """Exceptions that stop the process on purpose (a signal, rclpy's shutdown)."""
    if not isinstance(exc, Exception):
        return True
    return type(exc).__name__ == 'ExternalShutdownException'


class PeerGuard:
    """Counts and reports the failures of callbacks on outside data (module doc)."""

    def __init__(self, logger, *, period_s: float = WARN_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic,
                 on_failure: Callable[[str, str], None] | None = None,
                 alive: Callable[[], bool] = lambda: True):
        self.logger = logger
        self.alive = alive
        self.period_s = float(period_s)
        self.clock = clock
        self.on_failure = on_failure  # (source, text), after counting (the node's event)
        self.counts: dict[str, int] = {}
        self.last: str | None = None  # 'source: text' of the latest failure
        self._quiet_until: dict[str, float] = {}
        self._unreported: dict[str, int] = {}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def failed(self, source: str, exc: BaseException) -> None:
        """Count ``exc`` against ``source`` and warn unless ``source`` warned lately."""
        n = self.counts[source] = self.counts.get(source, 0) + 1
        text = describe(exc)
        self.last = f'{source}: {text}'
        now = self.clock()
        if now < self._quiet_until.get(source, -1.0):
            self._unreported[source] = self._unreported.get(source, 0) + 1
            return
        self._quiet_until[source] = now + self.period_s
        quiet = self._unreported.pop(source, 0)
        more = f', {quiet} more since the last warning' if quiet else ''
        self.logger.warning(f'{source}: dropped what a peer sent ({text}); {n} so far{more}; '
                            'the node goes on')
        if self.on_failure is not None:
            try:
                self.on_failure(source, text)
            except Exception:  # noqa: BLE001 - reporting must not fail the callback
                pass

    def wrap(self, source: str, fn: Callable, fallback: Callable | None = None, *,
             max_bytes: int | None = None) -> Callable:
        """``fn`` guarded: on an exception ``failed(source, exc)``, then
        ``fallback(exc, *args)`` is returned (None without one). With ``max_bytes`` (a raw
        subscription: the first argument is the message's bytes) a longer message is such
        a failure before ``fn`` is called."""

        def guarded(*args):
            try:
                if max_bytes is not None and len(args[0]) > max_bytes:
                    raise OversizeError(f'{len(args[0])} bytes, more than the {max_bytes} '
                                        'its type can hold')
                return fn(*args)
            except BaseException as exc:
                if _passes(exc):
                    raise
                if not self.alive():
                    return None  # the shutdown, not a peer (module doc)
                self.failed(source, exc)
                return None if fallback is None else fallback(exc, *args)

        guarded.__name__ = getattr(fn, '__name__', 'guarded')
        guarded.__wrapped__ = fn
        return guarded

    def executor_failure(self, exc: BaseException) -> None:
        """An exception out of ``executor.spin_once`` with the context still valid: what
        rclpy decoded for us (a /clock message, a service request) was not decodable."""
        self.failed('executor', exc)


def service_fallback(exc: BaseException, request, response):
    """A std_srvs-style response (success, message) saying why the request failed."""
    if hasattr(response, 'success'):
        response.success = False
    if hasattr(response, 'message'):
        response.message = f'failed: {describe(exc)}'
    return response


def parameters_fallback(exc: BaseException, params):
    """A parameter set refused with the reason, not an exception in rclpy's service."""
    from rcl_interfaces.msg import SetParametersResult

    return SetParametersResult(successful=False, reason=f'refused: {describe(exc)}')


def parameter_request_fallback(exc: BaseException, request, response):
    """A parameter service's answer to a request its callback failed on: every parameter
    of a set not answered yet refused with the reason; a get, list or describe answered
    with what it had (rclpy answers a name it does not know with nothing, too)."""
    from rcl_interfaces.msg import SetParametersResult

    reason = f'refused: {describe(exc)}'
    if hasattr(response, 'results'):  # SetParameters: one result a parameter, in order
        missing = len(request.parameters) - len(response.results)
        response.results.extend(SetParametersResult(successful=False, reason=reason)
                                for _ in range(max(0, missing)))
    elif isinstance(getattr(response, 'result', None), SetParametersResult):
        response.result = SetParametersResult(successful=False, reason=reason)
    return response


def no_type_description(overrides=()) -> list:
    """``overrides`` (rclpy Parameters) with rclpy's ~/get_type_description service off,
    for every node of ours. That service is rcl's own (C): a peer's malformed type hash
    is logged by rcl raw, 100 kB of it per line and several lines a request, with no
    rate limit and nothing Python can guard. Every type our nodes use is a standard ROS
    type (std_msgs, sensor_msgs, ...), whose description every ROS installation has."""
    from rclpy.parameter import Parameter

    given = list(overrides)
    if any(p.name == 'start_type_description_service' for p in given):
        return given
    return [*given, Parameter('start_type_description_service', value=False)]


#: requests a node's parameter services hold for it [per service], as its other services
#: (rclpy's qos_profile_services_default); rclpy's own parameter services hold 1000
SERVICE_DEPTH = 10


def parameter_services(node, depth: int = SERVICE_DEPTH):
    """rclpy's six parameter services (what ``Node(start_parameter_services=True)``
    creates: ``ros2 param`` talks to them) on ``node``, holding at most ``depth``
    requests each instead of rclpy's 1000 (``qos_profile_parameters``). A peer's flood of
    big requests (5 MB each) piled up to 1000 of them per service in the node's memory,
    and the executor, working through that backlog, fell seconds behind its other
    callbacks: the simulation stalled and wind/speed messages were lost (its
    subscription's depth filled). Past ``depth`` the middleware drops a flooding peer's
    oldest requests; a client sending one at a time, as ``ros2 param`` does, never meets
    it. The callbacks are rclpy's own (``rclpy.parameter_service.ParameterService``)."""
    import weakref

    from rcl_interfaces.srv import (
        DescribeParameters,
        GetParameters,
        GetParameterTypes,
        ListParameters,
        SetParameters,
        SetParametersAtomically,
    )
    from rclpy.parameter_service import ParameterService
    from rclpy.qos import QoSProfile, qos_profile_parameters

    qos = QoSProfile(depth=int(depth), reliability=qos_profile_parameters.reliability,
                     durability=qos_profile_parameters.durability,
                     history=qos_profile_parameters.history)

    # rclpy's ParameterService without its __init__ (which creates the services with
    # rclpy's QoS): its callbacks, served with the bounded QoS
    service = ParameterService.__new__(ParameterService)
    service._node_weak_ref = weakref.ref(node)
    # rclpy's callbacks raise on what a peer can send (a ParameterValue type 99: a
    # ValueError out of Parameter.from_parameter_msg): rclpy's executor then printed a
    # FATAL line with a traceback and the peer never had an answer. Guarded: counted on
    # the node's guard (its /diagnostics) once it has one, answered with a refusal.
    own = PeerGuard(node.get_logger(), alive=node.context.ok)

    def guarded(suffix, callback):
        def checked(request, response):
            if suffix.startswith('set_') and any(not p.name for p in request.parameters):
                # rclpy sets (declares) a parameter named '' on a node that allows no
                # undeclared ones; a name with a NUL arrives cut there ('\x00...': '')
                raise ValueError('a parameter name cannot be empty (a name with a NUL '
                                 'is cut there)')
            return callback(request, response)

        def serve(request, response):
            guard = getattr(node, 'guard', None)
            guard = guard if isinstance(guard, PeerGuard) else own
            return guard.wrap(f'parameters ({suffix})', checked,
                              parameter_request_fallback)(request, response)
        if suffix != 'set_parameters':
            return serve

        def set_each(request, response):
            # each parameter of a SetParameters on its own, as rclpy does: one that fails
            # is refused and the others are still set
            for param in request.parameters:
                one = SetParameters.Response()
                serve(SetParameters.Request(parameters=[param]), one)
                response.results.extend(one.results)
            return response
        return set_each

    for srv, suffix, callback in (
            (DescribeParameters, 'describe_parameters', service._describe_parameters_callback),
            (GetParameters, 'get_parameters', service._get_parameters_callback),
            (GetParameterTypes, 'get_parameter_types',
             service._get_parameter_types_callback),
            (ListParameters, 'list_parameters', service._list_parameters_callback),
            (SetParameters, 'set_parameters', service._set_parameters_callback),
            (SetParametersAtomically, 'set_parameters_atomically',
             service._set_parameters_atomically_callback)):
        node.create_service(srv, f'{node.get_name()}/{suffix}', guarded(suffix, callback),
                            qos_profile=qos)
    service.guard = own
    return service
