"""``swarm-foxglove``: a live view of the graph in Foxglove (the app connects to ``ws://HOST:PORT``).

A Foxglove WebSocket server (the Foxglove SDK's) offers every topic of the graph with its ``ros2msg`` schema
and the CDR bytes as received (the same channels as a recording), and ``/scene``: a ``foxglove.SceneUpdate``
of the newest messages (:mod:`swarm_infiltration.view.scene`) at ``scene_rate_hz``. The server listens on
127.0.0.1 unless ``host`` says otherwise (with a warning: the view is unauthenticated). It is a viewer and
costs the simulator nothing it needs: its subscriptions keep only the newest few samples, the scene is built
only while a client is subscribed, and a slow client loses frames in the server's backlog, never ticks.
"""

from __future__ import annotations

import argparse
import errno
import socket
import sys
from collections import Counter
from typing import Any

import foxglove
import numpy as np
from foxglove import Channel, Schema
from foxglove.channels import SceneUpdateChannel

from swarm_infiltration.launch.progress import PHASES
from swarm_infiltration.view.scene import SceneInputs, scene_update
from swarm_models.outputs import estimate_of
from swarm_msgs_py.convert import MalformedMessageError, unpack_ellipse_forecast, unpack_world_state
from swarm_msgs_py.definitions import schema_text
from swarm_msgs_py.diagnostics import OK, DiagnosticArray, diagnostic_array
from swarm_msgs_py.runtime import (
    QOS_DEFAULT,
    Node,
    ParameterDescriptor,
    ParameterSpec,
    UsageError,
    message_type,
    run_node,
)
from swarm_msgs_py.runtime.discovery import is_loopback
from swarm_msgs_py.topics import BY_NAME, TOPICS
from swarm_sim.admission import MAX_DEFENDERS, MAX_FORECAST_TICKS
from swarm_sim.views import path_points

PARAMETERS = (
    ParameterSpec("host", "127.0.0.1", ParameterDescriptor("address the WebSocket server listens on")),
    ParameterSpec("port", 8765, ParameterDescriptor("its TCP port (0: any free port)", from_value=0, to_value=65535)),
    ParameterSpec("scene_rate_hz", 15.0, ParameterDescriptor("rate of /scene", from_value=0.1, to_value=120.0)),
)
SCENE_TOPIC = "/scene"
VIEW_DEPTH = 4
"""Samples each subscription keeps: the view takes the newest and drops the rest."""


def live_warning(prog: str, args: argparse.Namespace) -> None:
    """Warn on stderr when the live view would listen beyond loopback (it is unauthenticated)."""
    if args.live and not is_loopback(args.live_host):
        print(
            f"{prog}: warning: --live-host {args.live_host}: the live view is unauthenticated; anyone who can "
            "reach that address sees the episode",
            file=sys.stderr,
        )


def live_port_problem(host: str, port: int) -> str | None:
    """Why the live view could not listen on ``host``:``port``, in one line that names a ``--live-port`` to try;
    None when it can (port 0: the system picks one)."""
    if port == 0:
        return None
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((host, port))
    except OSError as exc:
        if exc.errno != errno.EADDRINUSE:
            return f"--live-host {host}: the live view cannot listen there ({exc.strerror})"
        with socket.socket(family, socket.SOCK_STREAM) as spare:
            spare.bind((host, 0))
            free = spare.getsockname()[1]
        return f"--live-port {port}: the port is in use on {host}; try --live-port {free}"
    return None


class LiveView(Node):
    server: Any = None

    def __init__(self) -> None:
        super().__init__("foxglove")
        p = self.declare_parameters(PARAMETERS)
        if not is_loopback(p["host"]):
            self.get_logger().warning(
                "the live view listens on %s: anyone who can reach it sees the episode (no authentication)",
                p["host"],
            )
        self.inputs = SceneInputs()
        self.newest: dict[str, bytes] = {}
        self.skipped: Counter[str] = Counter()
        for topic in TOPICS:
            schema = Schema(name=topic.type, encoding="ros2msg", data=schema_text(topic.type).encode())
            channel = Channel(topic.name, schema=schema, message_encoding="cdr")
            qos = topic.qos.with_depth(VIEW_DEPTH)
            self.create_subscription(
                message_type(topic.type), topic.name, self._forward(topic.name, channel), qos, raw=True
            )
        self.create_subscription(
            DiagnosticArray, "/diagnostics", self.on_diagnostics, QOS_DEFAULT.with_depth(VIEW_DEPTH)
        )
        self.scene = SceneUpdateChannel(SCENE_TOPIC)
        # every channel exists before the server starts: a client that connects gets them in its first
        # advertisement (the SDK answers "Unknown channel ID" to a subscription that overtakes a later one)
        try:
            self.server = foxglove.start_server(name="swarm-infiltration", host=p["host"], port=p["port"])
        except Exception as exc:  # the SDK raises its own error types for a busy port or a bad address
            raise UsageError(f"parameter 'host'/'port' = {p['host']}:{p['port']} cannot be served: {exc}") from None
        self.get_logger().info("Foxglove live view on ws://%s:%d", p["host"], self.server.port)
        self.scenes = 0
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", QOS_DEFAULT)
        self.create_timer(1.0 / p["scene_rate_hz"], self.publish_scene)
        self.create_timer(1.0, self.publish_diagnostics)

    def _forward(self, topic: str, channel: Channel):
        def forward(data: bytes, source_ns: int) -> None:
            channel.log(data, log_time=source_ns or None)
            self.newest[topic] = data

        return forward

    def _take(self, topic: str) -> Any:
        """The newest sample of ``topic`` decoded, once (None: none new, or it does not decode)."""
        data = self.newest.pop(topic, None)
        if data is None:
            return None
        try:
            return message_type(BY_NAME[topic].type).deserialize(data, has_header=True)
        except Exception:  # any CDR the type cannot hold: the decoder's error types are not specified
            self.skipped[topic] += 1
            return None

    def update_inputs(self) -> None:
        """Fold the newest sample of each drawn topic into the scene's inputs; malformed ones are skipped."""
        readers = {
            "/swarm/state": lambda m: setattr(self.inputs, "world", unpack_world_state(m, MAX_DEFENDERS)),
            "/episode/status": lambda m: setattr(self.inputs, "phase", PHASES.get(m.phase, "")),
            "/visualization/markers": self._read_markers,
            "/attacker/plan": lambda m: setattr(self.inputs, "plan", path_points(m)),
            "/swarm_model/ellipses": self._read_ellipses,
            "/swarm_model/estimate": self._read_estimate,
        }
        for topic, read in readers.items():
            msg = self._take(topic)
            if msg is None:
                continue
            try:
                read(msg)
            except MalformedMessageError:
                self.skipped[topic] += 1

    def on_diagnostics(self, msg: Any) -> None:
        """Which waypoints the DSS estimate holds: the model's diagnostics say whether it inferred them."""
        for status in msg.status:
            if status.hardware_id == "swarm_model":
                inferred = {kv.key: kv.value for kv in status.values}.get("waypoints_inferred")
                if inferred is not None:
                    self.inputs.waypoints_kind = "W~" if inferred in ("0", "") else "inferred"

    def _read_markers(self, msg: Any) -> None:
        for marker in msg.markers:
            if marker.ns == "waypoints":
                points = np.array([[p.x, p.y] for p in marker.points], dtype=np.float64).reshape(-1, 2)
                if not np.all(np.isfinite(points)):
                    raise MalformedMessageError("waypoint marker holds NaN or inf", "non_finite")
                self.inputs.true_waypoints = points

    def _read_ellipses(self, msg: Any) -> None:
        series = unpack_ellipse_forecast(msg, MAX_FORECAST_TICKS)
        self.inputs.ellipses = {"observed": series.observed, "forecast": series.forecast}

    def _read_estimate(self, msg: Any) -> None:
        self.inputs.estimate = {**estimate_of(msg), "learned": list(msg.parameter_names), "iteration": msg.iteration}

    def publish_scene(self) -> None:
        if not self.scene.has_sinks():
            return
        self.update_inputs()
        if self.inputs.world is None:  # nothing to draw before the first world state
            return
        self.scene.log(scene_update(self.inputs))
        self.scenes += 1

    def publish_diagnostics(self) -> None:
        values = {"port": self.server.port, "scenes": self.scenes, "dropped.undecodable": self.undecodable()}
        values.update({f"skipped.{topic}": n for topic, n in sorted(self.skipped.items())})
        stamp = self.inputs.world.stamp_ns if self.inputs.world is not None else 0
        self.diag_pub.publish(diagnostic_array(stamp, "foxglove", values, OK))

    def destroy_node(self) -> None:
        if self.server is not None:  # None when the server never started
            self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(
        LiveView, prog="swarm-foxglove", description=__doc__.splitlines()[0], parameters=PARAMETERS, args=args
    )


if __name__ == "__main__":
    sys.exit(main())
