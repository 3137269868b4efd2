"""ROS 2 services as rmw_cyclonedds_cpp serves them, so that rclpy and rclcpp clients (``ros2 param``,
``ros2 service call``) can call our nodes.

A service ``/node/name`` of type ``pkg/srv/Type`` is a reader of ``rq/node/nameRequest`` and a writer of
``rr/node/nameReply`` (reliable, keep-last 10, volatile: rmw's services profile) whose samples are the
``_Request`` and ``_Response`` messages behind :data:`~swarm_msgs_py.runtime.types.REQUEST_HEADER`. Both
endpoints carry USER_DATA ``serviceid=<id>;typehash=<hash>;``: a client takes a service as available once it
has matched a request reader and a reply writer with the same ``serviceid``. A reply repeats the request's
header. rmw_cyclonedds_cpp holds a reply back (up to 100 ms) until the reply writer has matched the reader of
the client that asked (its ``clientid``); here such a reply waits, without blocking the node, for up to
``REPLY_WAIT_S`` and is then sent regardless.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from typing import Any

from cyclonedds.core import ReadCondition, WaitSet
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader

from swarm_msgs_py.definitions import type_hash
from swarm_msgs_py.runtime.binding import (
    ANY_STATE,
    matched_publications,
    matched_subscriptions,
    publication_user_data,
    subscription_user_data,
    take_raw,
)
from swarm_msgs_py.runtime.qos import QoSProfile, to_dds_qos
from swarm_msgs_py.runtime.types import REQUEST_HEADER, message_type, service_wire_type

QOS_SERVICES = QoSProfile(depth=10)
"""rmw_qos_profile_services_default: reliable, keep-last 10, volatile."""
REPLY_WAIT_S = 1.0
_ids = itertools.count(1)


def _user_data_key(data: bytes | None, key: str) -> str | None:
    """The value of ``key=value;`` in an endpoint's USER_DATA, or None."""
    for item in (data or b"").decode(errors="replace").split(";"):
        name, _, value = item.partition("=")
        if name == key:
            return value
    return None


def service_id(participant_guid: bytes) -> str:
    """A new client/service id in rmw_cyclonedds_cpp's form: the participant's 12-byte GUID prefix and a
    big-endian counter, as hex bytes joined by dots."""
    raw = participant_guid[:12] + next(_ids).to_bytes(4, "big")
    return f"{raw[0]:02x}." + ".".join(f"{b:x}" for b in raw[1:])


def _endpoints(ctx: Any, srv_type: str, name: str, role: str) -> tuple[tuple, tuple]:
    """(class, topic, QoS) of the request and of the reply of service ``name``, for a ``serviceid`` (server)
    or ``clientid`` (client) ``role``: one new id shared by both endpoints, and each one's type hash."""
    ident = f"{role}={service_id(ctx.participant.guid.bytes)};"
    out = []
    for suffix, topic in (("_Request", f"rq{name}Request"), ("_Response", f"rr{name}Reply")):
        cls = service_wire_type(f"{srv_type}{suffix}")
        user_data = f"{ident}typehash={type_hash(f'{srv_type}{suffix}')};".encode()
        out.append((cls, ctx.topic(topic, cls), to_dds_qos(QOS_SERVICES, user_data)))
    return out[0], out[1]


class Service:
    """One service of a node: ``handler(request)`` returns the response's fields as a dict; a request that
    cannot be decoded, or whose handler raises, is dropped and counted (``dropped``), never raised."""

    def __init__(self, node: Any, srv_type: str, name: str, handler: Callable[[Any], dict[str, Any]]) -> None:
        ctx = node.context
        self.name = name
        self.handler = handler
        (self.request_cls, *request), (self.response_cls, *reply) = _endpoints(ctx, srv_type, name, "serviceid")
        self.reader = DataReader(ctx.participant, request[0], qos=request[1])
        self.writer = DataWriter(ctx.participant, reply[0], qos=reply[1])
        response = message_type(f"{srv_type}_Response")
        self.response_fields = {f.name for f in response.__dataclass_fields__.values()}
        self.condition = ReadCondition(self.reader, ANY_STATE)
        ctx.waitset.attach(self.condition)
        self._context = ctx
        self.pending: list[tuple[float, str | None, Any]] = []
        self.served = 0
        self.dropped = 0

    def _client_reader_matched(self, client: str | None) -> bool:
        if client is None:
            return True
        return any(
            _user_data_key(subscription_user_data(self.writer, handle), "clientid") == client
            for handle in matched_subscriptions(self.writer)
        )

    def _client_of(self, publication_handle: int) -> str | None:
        return _user_data_key(publication_user_data(self.reader, publication_handle), "clientid")

    def take_and_dispatch(self) -> int:
        """Answer every waiting request, and send the replies whose client can now hear them."""
        answered = 0
        for data, info in take_raw(self.reader, 64):
            if not info.valid_data:
                continue
            try:
                request = self.request_cls.deserialize(data, has_header=True)
                fields = self.handler(request)
                header = {name: getattr(request, name) for name, _ in REQUEST_HEADER}
                reply = self.response_cls(**header, **{k: v for k, v in fields.items() if k in self.response_fields})
            except Exception:
                self.dropped += 1
                continue
            self.pending.append((time.monotonic() + REPLY_WAIT_S, self._client_of(info.publication_handle), reply))
            answered += 1
        self._flush()
        return answered

    def _flush(self) -> None:
        now, waiting = time.monotonic(), []
        for deadline, client, reply in self.pending:
            if now >= deadline or self._client_reader_matched(client):
                self.writer.write(reply)
                self.served += 1
            else:
                waiting.append((deadline, client, reply))
        self.pending = waiting

    def destroy(self) -> None:
        if self._context.waitset is not None:
            self._context.waitset.detach(self.condition)


class Client:
    """A client of a ROS 2 service, framed as rmw_cyclonedds_cpp frames one (module docstring): ``call``
    sends a request and waits for its reply (a service of another process; one in this process needs its
    node spun meanwhile)."""

    def __init__(self, node: Any, srv_type: str, name: str) -> None:
        ctx = node.context
        (self.request_cls, *request), (self.response_cls, *reply) = _endpoints(ctx, srv_type, name, "clientid")
        self.writer = DataWriter(ctx.participant, request[0], qos=request[1])
        self.reader = DataReader(ctx.participant, reply[0], qos=reply[1])
        self.client_id = int.from_bytes(ctx.participant.guid.bytes[8:16], "little") ^ next(_ids)
        self.sequence = 0
        self.waitset = WaitSet(ctx.participant)
        self.waitset.attach(ReadCondition(self.reader, ANY_STATE))

    def service_is_ready(self) -> bool:
        return bool(matched_subscriptions(self.writer)) and bool(matched_publications(self.reader))

    def call(self, timeout_s: float = 5.0, **fields: Any) -> Any | None:
        """The reply (the response's fields, behind the header) to a request of ``fields``; None on timeout."""
        self.sequence += 1
        self.writer.write(self.request_cls(client_id=self.client_id, sequence_number=self.sequence, **fields))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for reply in self.reader.take(N=16):
                if (reply.client_id, reply.sequence_number) == (self.client_id, self.sequence):
                    return reply
            self.waitset.wait(int(max(deadline - time.monotonic(), 0.0) * 1e9))
        return None
