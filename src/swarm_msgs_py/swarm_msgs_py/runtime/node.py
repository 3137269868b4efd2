"""Node, publishers, subscriptions, timers and clocks: the rclpy-shaped core of the runtime.

One :class:`Context` per process owns the DDS participant (USER_DATA ``enclave=<name>;``; secured as
:mod:`swarm_msgs_py.runtime.security` reads rcl's variables), the wait set that
:mod:`swarm_msgs_py.runtime.spin` blocks on, and the ``ros_discovery_info`` writer through which ROS 2 tools
learn our node names (rmw_dds_common/ParticipantEntitiesInfo with 16-byte gids, as rmw_cyclonedds does).
Every reader and writer carries USER_DATA ``typehash=RIHS01_...;`` with its type's REP 2011 hash.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

# The raw-bytes write of the binding (the raw take is in binding.py): a malformed sample can be dropped alone,
# and recorded CDR can be replayed without decoding it.
from cyclonedds._clayer import ddspy_write
from cyclonedds.core import DDSException, ReadCondition, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from swarm_msgs_py.definitions import type_hash
from swarm_msgs_py.runtime.arguments import RosArguments, UsageError, parse_ros_arguments, resolve_topic
from swarm_msgs_py.runtime.binding import (
    ANY_STATE,
    matched_publications,
    subscription_count,
    subscription_keys,
    take_raw,
)
from swarm_msgs_py.runtime.discovery import DiscoveryConfig, discovery_from_env
from swarm_msgs_py.runtime.parameter_services import ParameterServices
from swarm_msgs_py.runtime.parameters import ParameterDescriptor, ParameterSpec, coerce
from swarm_msgs_py.runtime.qos import QOS_LATCHED, Durability, QoSProfile, as_profile, to_dds_qos
from swarm_msgs_py.runtime.security import security_from_env
from swarm_msgs_py.runtime.services import Service
from swarm_msgs_py.runtime.types import message_type, ros_type_name

DISCOVERY_TOPIC = "ros_discovery_info"
QOS_GRAPH = QoSProfile(depth=64, durability=Durability.TRANSIENT_LOCAL)
"""A reader of ``ros_discovery_info``: every participant's latched announcement, a burst of them at once."""
TIME_TYPE = "builtin_interfaces/msg/Time"


def _typehash_user_data(cls: type) -> bytes:
    return f"typehash={type_hash(ros_type_name(cls))};".encode()


class Context:
    """Process-wide state: ROS arguments, the participant, the wait set and the ROS graph announcement."""

    def __init__(
        self,
        args: list[str] | None = None,
        discovery: DiscoveryConfig | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        """``env``: where rcl's variables are read (the process's environment by default)."""
        self.arguments: RosArguments = parse_ros_arguments(sys.argv[1:] if args is None else args)
        self.discovery = discovery or discovery_from_env(env)
        xml = self.discovery.cyclonedds_xml()
        self._domain = Domain(self.discovery.domain_id, xml) if xml is not None else None
        self.security = security_from_env(self.arguments.enclave, env)
        self.participant = self._participant()
        self.waitset = WaitSet(self.participant)
        self.nodes: list[Node] = []
        self._topics: dict[str, Topic] = {}
        info_type = message_type("rmw_dds_common/msg/ParticipantEntitiesInfo")
        self._info_type = info_type
        self._gid_type = message_type("rmw_dds_common/msg/Gid")
        self._node_info_type = message_type("rmw_dds_common/msg/NodeEntitiesInfo")
        self._discovery_writer = DataWriter(
            self.participant,
            self.topic(DISCOVERY_TOPIC, info_type),
            qos=to_dds_qos(QOS_LATCHED, _typehash_user_data(info_type)),
        )
        self.ok = True
        self.stop_requested = False
        self.exit_code = 0

    def _participant(self) -> DomainParticipant:
        """The process's participant: in its enclave (``enclave=<name>;``), secured when rcl's variables say so."""
        name = self.security.enclave if self.security else (self.arguments.enclave or "/")
        policies = self.security.policies() if self.security else []
        qos = Qos(Policy.Userdata(data=f"enclave={name};".encode()), *policies)
        try:
            return DomainParticipant(self.discovery.domain_id, qos=qos)
        except DDSException as exc:
            if self.security is None:
                raise
            raise UsageError(
                f"enclave {name!r} ({self.security.directory}) could not be loaded by DDS Security: {exc}; "
                "check that its certificates come from the keystore's CA and its permissions cover domain "
                f"{self.discovery.domain_id}"
            ) from None

    def request_stop(self, exit_code: int = 0) -> None:
        """Make ``spin`` return (a node ending its own run, or SIGINT/SIGTERM)."""
        self.stop_requested = True
        self.exit_code = max(self.exit_code, exit_code)

    def topic(self, dds_name: str, cls: type) -> Topic:
        """The DDS topic of a name, created once per process (so a node can both publish and subscribe)."""
        existing = self._topics.get(dds_name)
        if existing is not None:
            if existing.data_type is not cls:
                raise ValueError(
                    f"topic {dds_name!r} already has type {ros_type_name(existing.data_type)}, not {ros_type_name(cls)}"
                )
            return existing
        self._topics[dds_name] = Topic(self.participant, dds_name, cls)
        return self._topics[dds_name]

    def gid(self, entity: Any) -> Any:
        return self._gid_type(data=entity.guid.bytes)

    def announce(self) -> None:
        """Publish this participant's nodes with their reader and writer gids on ``ros_discovery_info``."""
        nodes = [
            self._node_info_type(
                node_namespace=node.get_namespace(),
                node_name=node.get_name(),
                reader_gid_seq=[self.gid(e.reader) for e in (*node.subscriptions, *node.services)],
                writer_gid_seq=[self.gid(e.writer) for e in (*node.publishers, *node.services)],
            )
            for node in self.nodes
        ]
        self._discovery_writer.write(self._info_type(gid=self.gid(self.participant), node_entities_info_seq=nodes))

    def shutdown(self) -> None:
        """Delete every DDS entity of this process (nodes first, then the participant)."""
        if not self.ok:
            return
        self.ok = False
        for node in list(self.nodes):
            node.destroy_node()
        self._discovery_writer = None
        self._topics.clear()
        self.waitset = None
        self.participant = None
        self._domain = None


_default_context: Context | None = None


def init(args: list[str] | None = None) -> Context:
    """Parse ROS arguments and create the process's participant (``rclpy.init``)."""
    global _default_context
    if _default_context is None or not _default_context.ok:
        _default_context = Context(args)
    return _default_context


def default_context() -> Context:
    return init() if _default_context is None or not _default_context.ok else _default_context


def shutdown() -> None:
    """Destroy every node and the participant of the default context (``rclpy.shutdown``)."""
    global _default_context
    if _default_context is not None:
        _default_context.shutdown()
        _default_context = None


class Publisher:
    """A DDS writer on ``rt/<topic>``; ``publish`` sends one message, ``publish_raw`` already-encoded CDR."""

    def __init__(self, node: Node, cls: type, topic: str, qos: QoSProfile) -> None:
        self.msg_type = cls
        self.topic_name = topic
        self.qos = qos
        ctx = node.context
        self.writer = DataWriter(
            ctx.participant, ctx.topic(f"rt{topic}", cls), qos=to_dds_qos(qos, _typehash_user_data(cls))
        )

    def publish(self, msg: Any) -> None:
        self.writer.write(msg)

    def publish_raw(self, data: bytes) -> None:
        """Send bytes that are already XCDR1 with encapsulation header (as recorded in an MCAP file)."""
        ret = ddspy_write(self.writer._ref, data)
        if ret < 0:
            raise RuntimeError(f"writing raw sample on {self.topic_name} failed ({ret})")

    def get_subscription_count(self) -> int:
        return subscription_count(self.writer)

    def matched_reader_gids(self) -> set[bytes]:
        """The gids of the readers matched with this writer now (as ``ros_discovery_info`` lists them)."""
        return subscription_keys(self.writer)


class Subscription:
    """A DDS reader on ``rt/<topic>``; samples that fail to decode are dropped and counted, never raised."""

    def __init__(
        self,
        node: Node,
        cls: type,
        topic: str,
        callback: Callable[..., None],
        qos: QoSProfile,
        raw: bool = False,
        sent_at: bool = False,
        dds_topic: str | None = None,
    ) -> None:
        """``dds_topic``: the DDS topic's own name, for a ROS 2 topic outside ``rt/`` (``ros_discovery_info``)."""
        self.msg_type = cls
        self.topic_name = topic
        self.callback = callback
        self.qos = qos
        self.raw = raw
        self.sent_at = sent_at
        self.received = 0
        self.dropped = 0
        ctx = node.context
        self.reader = DataReader(
            ctx.participant,
            ctx.topic(dds_topic or f"rt{topic}", cls),
            qos=to_dds_qos(qos, _typehash_user_data(cls)),
        )
        self.condition = ReadCondition(self.reader, ANY_STATE)
        ctx.waitset.attach(self.condition)
        self._context = ctx

    def get_publisher_count(self) -> int:
        return len(matched_publications(self.reader))

    def take_and_dispatch(self) -> int:
        """Deliver every waiting sample to the callback (the raw bytes if ``raw``); return how many."""
        delivered = 0
        for data, info in take_raw(self.reader, 256):
            if not info.valid_data:
                continue
            self.received += 1
            if self.raw:
                self.callback(data, info.source_timestamp)
                delivered += 1
                continue
            try:
                msg = self.msg_type.deserialize(data, has_header=True)
            except Exception:
                self.dropped += 1
                continue
            if self.sent_at:
                self.callback(msg, info.source_timestamp)
            else:
                self.callback(msg)
            delivered += 1
        return delivered

    def destroy(self) -> None:
        if self._context.waitset is not None:
            self._context.waitset.detach(self.condition)


class Timer:
    """Calls ``callback`` every ``period`` seconds on absolute monotonic deadlines (start + k·period).

    A late call does not shift later deadlines. A deadline that has already passed when the previous call
    returns is an overrun (counted in ``overruns``): it is skipped, as rclpy does, or with ``catch_up`` it is
    still served at once, so that the number of calls keeps matching the elapsed time (a fixed-step
    simulator must not drift). ``expected_call_time_ns`` and ``actual_call_time_ns`` describe the current
    call, as rclpy's TimerInfo does.
    """

    def __init__(self, period_s: float, callback: Callable[[], None], catch_up: bool = False) -> None:
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"timer period {period_s!r} is invalid: expected a positive number of seconds")
        self.period_ns = round(period_s * 1e9)
        self.callback = callback
        self.next_call_ns = time.monotonic_ns() + self.period_ns
        self.expected_call_time_ns = 0
        self.actual_call_time_ns = 0
        self.calls = 0
        self.overruns = 0
        self.catch_up = catch_up
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True

    def reset(self) -> None:
        """Restart the schedule from now, as rclpy's ``Timer.reset``."""
        self.cancelled = False
        self.next_call_ns = time.monotonic_ns() + self.period_ns

    def fire_if_due(self, now_ns: int) -> bool:
        if self.cancelled or now_ns < self.next_call_ns:
            return False
        self.expected_call_time_ns = self.next_call_ns
        self.actual_call_time_ns = now_ns
        missed = (now_ns - self.next_call_ns) // self.period_ns
        if self.catch_up:  # late by a whole period: an overrun, served now all the same
            self.overruns += missed > 0
            self.next_call_ns += self.period_ns
        else:
            self.overruns += missed
            self.next_call_ns += (missed + 1) * self.period_ns
        self.calls += 1
        self.callback()
        return True


class Time:
    """A point in time in nanoseconds (``rclpy.time.Time``)."""

    __slots__ = ("nanoseconds",)

    def __init__(self, nanoseconds: int = 0) -> None:
        self.nanoseconds = int(nanoseconds)

    def to_msg(self) -> Any:
        sec, nanosec = divmod(self.nanoseconds, 1_000_000_000)
        return message_type(TIME_TYPE)(sec=sec, nanosec=nanosec)

    @staticmethod
    def from_msg(msg: Any) -> Time:
        return Time(msg.sec * 1_000_000_000 + msg.nanosec)


class Clock:
    """Wall-clock ROS time, or the latest /clock message when the node's ``use_sim_time`` is true."""

    def __init__(self, sim_time: bool = False) -> None:
        self.sim_time = sim_time
        self._sim_ns = 0

    def set_sim_time(self, msg: Any) -> None:
        self._sim_ns = Time.from_msg(msg.clock).nanoseconds

    def now(self) -> Time:
        return Time(self._sim_ns if self.sim_time else time.time_ns())


class Node:
    """An rclpy-shaped node: parameters, publishers, subscriptions, timers, a logger and a clock."""

    def __init__(self, node_name: str, *, namespace: str = "", context: Context | None = None) -> None:
        self.context = context or default_context()
        args = self.context.arguments
        self._name = args.node_name or node_name
        self._namespace = args.namespace or namespace or "/"
        self._overrides = args.overrides_for(self._name, self._namespace)
        self._parameters: dict[str, Any] = {}
        self._specs: dict[str, ParameterSpec] = {}
        self._live: dict[str, Callable[[Any], None]] = {}
        self.parameter_services: ParameterServices | None = None
        self.publishers: list[Publisher] = []
        self.subscriptions: list[Subscription] = []
        self.services: list[Service] = []
        self.timers: list[Timer] = []
        self._logger = _make_logger(self.get_fully_qualified_name(), args.log_level)
        self.context.nodes.append(self)
        use_sim = self.declare_parameter(
            "use_sim_time", False, ParameterDescriptor("follow /clock instead of the wall clock")
        )
        self._clock = Clock(sim_time=use_sim)
        if use_sim:
            self.create_subscription(
                message_type("rosgraph_msgs/msg/Clock"),
                "/clock",
                self._clock.set_sim_time,
                QoSProfile(depth=1),
            )
        self.context.announce()

    # names ----------------------------------------------------------------------------------------
    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return f"{self._namespace.rstrip('/')}/{self._name}"

    def resolve_topic_name(self, topic: str) -> str:
        return resolve_topic(topic, self._name, self._namespace, self.context.arguments.remaps)

    # parameters -----------------------------------------------------------------------------------
    def declare_parameter(
        self,
        name: str,
        value: Any = None,
        descriptor: ParameterDescriptor | None = None,
        kind: type | None = None,
    ) -> Any:
        """Declare a parameter and return its value (the override from the command line, else ``value``)."""
        spec = ParameterSpec(name, value, descriptor or ParameterDescriptor(), kind)
        if name in self._specs:
            raise ValueError(f"parameter {name!r} is already declared")
        self._specs[name] = spec
        override = self._overrides.get(name)
        chosen = override.value if override is not None else value
        self._parameters[name] = coerce(spec, chosen, self._name, override.source if override else "")
        return self._parameters[name]

    def declare_parameters(self, specs: Iterable[ParameterSpec]) -> dict[str, Any]:
        """Declare the node's whole parameter set and return the values by name; then refuse an override
        of a name the node does not declare (:meth:`check_undeclared_overrides`), so that a mistyped name
        fails here, before the node compiles its kernels or subscribes to anything."""
        values = {s.name: self.declare_parameter(s.name, s.default, s.descriptor, s.kind) for s in specs}
        self.check_undeclared_overrides()
        return values

    def get_parameter(self, name: str) -> Any:
        if name not in self._parameters:
            raise KeyError(f"parameter {name!r} is not declared")
        return self._parameters[name]

    def parameter_specs(self) -> dict[str, ParameterSpec]:
        """Every declared parameter's spec, by name, in declaration order."""
        return dict(self._specs)

    def allow_live_change(self, name: str, apply: Callable[[Any], None]) -> None:
        """Let ``name`` change while the node runs (``ros2 param set``): ``apply(value)`` puts a checked new
        value into effect. Every other parameter is read once at start and stays read-only."""
        if name not in self._specs:
            raise KeyError(f"parameter {name!r} is not declared")
        self._live[name] = apply

    def is_live(self, name: str) -> bool:
        return name in self._live and not self._specs[name].descriptor.read_only

    def check_parameter(self, name: str, value: Any) -> Any:
        """``value`` in the parameter's type if ``name`` may be set to it now; else a UsageError that says why."""
        spec = self._specs.get(name)
        if spec is None:
            raise UsageError(f"parameter '{name}' is not declared by node '{self._name}'")
        if not self.is_live(name):
            live = ", ".join(sorted(n for n in self._live if self.is_live(n))) or "none"
            raise UsageError(
                f"parameter '{name}' of node '{self._name}' is read-only while the node runs "
                f"(it is read at start; these can change: {live})"
            )
        return coerce(spec, value, self._name)

    def set_parameter(self, name: str, value: Any) -> None:
        """Set a live parameter (:meth:`allow_live_change`) and put it into effect; UsageError if refused."""
        checked = self.check_parameter(name, value)
        try:
            self._live[name](checked)
        except Exception as exc:
            where = f"parameter '{name}' of node '{self._name}'"
            raise UsageError(f"{where} = {value!r} could not be applied: {exc}") from exc
        self._parameters[name] = checked

    def start_parameter_services(self) -> ParameterServices:
        """Serve this node's parameters to ROS 2 tools (:mod:`.parameter_services`); ``run_node`` calls it
        once the node is built."""
        if self.parameter_services is None:
            self.parameter_services = ParameterServices(self)
        return self.parameter_services

    def check_undeclared_overrides(self) -> None:
        """Refuse parameters given for this node that it never declared (typos must not pass silently)."""
        # A wildcard entry of a shared params file may be meant for other nodes; anything else is ours.
        unknown = sorted(
            name
            for name, ov in self._overrides.items()
            if name not in self._specs and (ov.node_key != "/**" or ov.source == "command line")
        )
        if unknown:
            name = unknown[0]
            raise UsageError(
                f"unknown parameter '{name}' (from {self._overrides[name].source}) for node "
                f"'{self._name}'; accepted: {', '.join(sorted(self._specs))}"
            )

    # entities ------------------------------------------------------------------------------------
    def create_publisher(self, msg_type: type, topic: str, qos: QoSProfile | int) -> Publisher:
        pub = Publisher(self, msg_type, self.resolve_topic_name(topic), as_profile(qos))
        self.publishers.append(pub)
        self.context.announce()
        return pub

    def create_subscription(
        self,
        msg_type: type,
        topic: str,
        callback: Callable[[Any], None],
        qos: QoSProfile | int,
        *,
        raw: bool = False,
        sent_at: bool = False,
    ) -> Subscription:
        """Subscribe; with ``raw`` the callback gets ``(cdr_bytes, source_timestamp_ns)`` instead of a message,
        with ``sent_at`` ``(message, source_timestamp_ns)`` (when the writer wrote it, on the writer's clock)."""
        sub = Subscription(self, msg_type, self.resolve_topic_name(topic), callback, as_profile(qos), raw, sent_at)
        self.subscriptions.append(sub)
        self.context.announce()
        return sub

    def create_graph_subscription(self, callback: Callable[[Any], None]) -> Subscription:
        """Read ``ros_discovery_info`` (each participant's nodes and their readers' and writers' gids, latched), as
        ROS 2 tools read the node graph (:class:`swarm_msgs_py.runtime.graph.NodeGraph`)."""
        info = self.context._info_type
        sub = Subscription(self, info, DISCOVERY_TOPIC, callback, QOS_GRAPH, dds_topic=DISCOVERY_TOPIC)
        self.subscriptions.append(sub)
        return sub

    def undecodable(self) -> int:
        """Samples this node's subscriptions received but could not decode (dropped, never raised)."""
        return sum(sub.dropped for sub in self.subscriptions)

    def create_service(self, srv_type: str, name: str, handler: Callable[[Any], dict[str, Any]]) -> Service:
        """Serve ``srv_type`` (``pkg/srv/Type``) at ``name`` (relative names are the node's own:
        ``list_parameters`` is ``/<namespace>/<node>/list_parameters``); see :mod:`.services`."""
        full = name if name.startswith("/") else f"{self.get_fully_qualified_name()}/{name}"
        service = Service(self, srv_type, full, handler)
        self.services.append(service)
        self.context.announce()
        return service

    def create_timer(self, timer_period_sec: float, callback: Callable[[], None], *, catch_up: bool = False) -> Timer:
        timer = Timer(timer_period_sec, callback, catch_up)
        self.timers.append(timer)
        return timer

    def get_logger(self) -> logging.Logger:
        return self._logger

    def get_clock(self) -> Clock:
        return self._clock

    def destroy_node(self) -> None:
        """Delete this node's readers, writers and timers and withdraw it from the ROS graph."""
        for sub in (*self.subscriptions, *self.services):
            sub.destroy()
        self.subscriptions.clear()
        self.services.clear()
        self.publishers.clear()
        self.timers.clear()
        if self in self.context.nodes:
            self.context.nodes.remove(self)
            if self.context.ok:
                self.context.announce()


def _make_logger(name: str, level: str) -> logging.Logger:
    logger = logging.getLogger(f"ros{name.replace('/', '.')}")
    if not logger.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter(f"[%(levelname)s] [%(created).3f] [{name.lstrip('/')}]: %(message)s"))
        logger.addHandler(handler)
        logger.propagate = False
    logger.setLevel({"warn": "WARNING", "fatal": "CRITICAL"}.get(level, level.upper()))
    return logger
