"""One episode as a real node graph: simulator, model (unless naive), planner and recorder, each its own OS
process and DDS participant, on one ROS domain (ARCHITECTURE.md sections 6 and 9).

The simulator's tick 0 waits until every node has subscribed to /swarm/state, so no planner gets a head
start. The launcher itself joins the domain to read /episode/status and the nodes' /diagnostics. Children
die with the launcher (PR_SET_PDEATHSIG), are stopped on SIGINT/SIGTERM, and are killed when they do not
stop; SIGINT and SIGTERM end :meth:`EpisodeLauncher.run` with :class:`EpisodeInterruptedError` (the CLI exits
128 + the signal's number).

A node that dies does not take the others down (ARCHITECTURE.md section 9). A usage error (exit status 2)
or the simulator's death fails the episode at once. Any other death of the model, planner or recorder is
reported with the node's name, status or signal, and log tail; with ``respawn`` the model and the planner
are started again (as launch_ros's ``respawn=True``, at most :data:`MAX_RESPAWNS` times each; the summary
counts the restarts), and without it the episode goes on to its outcome, then fails
(:class:`EpisodeFailedError`, carrying the summary): that outcome was not reached by the graph as configured.
The live view (``live_host``, :mod:`swarm_infiltration.view.live`) only shows the episode: its death is reported
and fails nothing. With ``progress``, a status line on the terminal (:mod:`swarm_infiltration.launch.progress`).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from attacker_planner.episode_graph import START_TIMEOUT_S, episode_settings, node_parameters
from attacker_planner.registry import DEFAULT_PLANNER
from swarm_infiltration.launch.progress import PHASES, Progress
from swarm_models.perception import perception_params
from swarm_msgs_py import __version__
from swarm_msgs_py.convert import EpisodeStatus, WorldState
from swarm_msgs_py.diagnostics import DiagnosticArray, values_of
from swarm_msgs_py.runtime import QOS_BEST_EFFORT_LATEST, QOS_DEFAULT, QOS_LATCHED, Context, Node, spin_once
from swarm_msgs_py.runtime.discovery import DiscoveryConfig
from swarm_msgs_py.runtime.security import enforced
from swarm_sim.scenario import TICKS_PER_SECOND, load_scenario
from swarm_sim.sensing import sensor_of

MODULES = {
    "simulator": "swarm_sim.simulator_node",
    "model": "swarm_models.model_node",
    "planner": "attacker_planner.planner_node",
    "recorder": "swarm_infiltration.recording.recorder",
    "live": "swarm_infiltration.view.live",
}


ENCLAVES = {
    "simulator": "/simulator",
    "model": "/swarm_model",
    "planner": "/planner",
    "recorder": "/recorder",
    "live": "/foxglove",
}
"""Each node's name, which is also the enclave it runs in when the episode is secure
(:data:`swarm_infiltration.security.policy.GRAPH`); the launcher's own monitor is ``/launcher``. Tick 0 waits for
the readers of every node but the simulator."""
MONITOR = "/launcher"
RESPAWNABLE = ("model", "planner")
VIEWERS = ("live",)
"""Nodes whose death is reported but does not fail the episode: they only show it."""
MAX_RESPAWNS = 5
"""Restarts of one node in one episode, beyond which a crash loop fails the episode."""


class EpisodeFailedError(RuntimeError):
    """A node failed (crashed, hung at start-up or never produced an outcome); ``summary`` is the episode's
    summary when it still ended with an outcome."""

    def __init__(self, message: str, summary: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.summary = summary


class EpisodeInterruptedError(EpisodeFailedError):
    """SIGINT or SIGTERM stopped the episode (``signum``)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def exit_description(code: int) -> str:
    """How a process ended, from its ``Popen.returncode``: 'exited with status 1', 'was killed by SIGKILL'."""
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def assignment(item: str) -> tuple[str, Any]:
    """A node parameter given as ``NAME:=VALUE`` (ros2's form): its name and its YAML value."""
    name, _, text = item.partition(":=")
    return name, yaml.safe_load(text)


@dataclass
class EpisodeConfig:
    scenario: str = "medium"
    defenders: int = 60
    planner: str = DEFAULT_PLANNER
    seed: int = 0
    rate_hz: float = 60.0
    time_limit_s: float = 300.0
    start_bearing_deg: float | None = None
    record: str | None = None
    domain_id: int | None = None
    sim_params: list[str] = field(default_factory=list)
    model_params: list[str] = field(default_factory=list)
    planner_params: list[str] = field(default_factory=list)
    respawn: bool = False
    live_host: str | None = None
    live_port: int = 8765
    sensing: str = "off"
    sensing_overrides: dict[str, Any] = field(default_factory=dict)
    metres_per_px: float = 1.0
    keystore: str | None = None
    """A secure episode's keystore (absolute; :func:`swarm_infiltration.security.keystore.episode_keystore`):
    every node runs in its enclave of :data:`ENCLAVES` under ``ROS_SECURITY_STRATEGY=Enforce``. None: plain."""

    def sensing_settings(self) -> tuple[str, dict[str, Any], float]:
        """The sensing mode, its overrides and ``metres_per_px``: this config's, where ``sim_params`` items
        (``sensing.profile:=field``, ``sensing.range_px:=600``, ``metres_per_px:=0.05``, as a sweep gives them) do not
        set them."""
        mode, overrides, metres = self.sensing, dict(self.sensing_overrides), self.metres_per_px
        for name, value in map(assignment, self.sim_params):
            if name == "sensing.profile":
                mode = str(value)
            elif name.startswith("sensing."):
                overrides[name.removeprefix("sensing.")] = value
            elif name == "metres_per_px":
                metres = float(value)
        return mode, overrides, metres

    def sensed_parameters(self) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
        """Sensing mode's parameters (ARCHITECTURE.md section 11): the simulator's, and the model's and
        planner's input parameters that match its sensor; (None, None) with sensing off. Raises ValueError
        for a sensor that is not accepted."""
        mode, overrides, metres = self.sensing_settings()
        sensor = sensor_of(mode, overrides)
        if sensor is None:
            return None, None
        sim = {
            "sensing.profile": mode,
            **{f"sensing.{name}": value for name, value in overrides.items() if value is not None},
            "metres_per_px": metres,
        }
        perception = asdict(perception_params(sensor, load_scenario(self.scenario), metres))
        return sim, {"tracked": sensor.identities, **perception}

    def node_commands(self, observers: int = 0) -> dict[str, list[str]]:
        """The command line of each node of this episode; ``observers``: other subscribers of /swarm/state
        (the launcher's status line) that tick 0 waits for."""
        sensing, perception = self.sensed_parameters()
        params = node_parameters(
            self.planner,
            self.scenario,
            self.defenders,
            self.seed,
            self.rate_hz,
            self.time_limit_s,
            self.start_bearing_deg,
            recorders=(self.record is not None) + (self.live_host is not None) + observers,
            sensing=sensing,
            perception=perception,
        )
        readers = [*params, *["recorder"] * (self.record is not None), *["live"] * (self.live_host is not None)]
        readers = [ENCLAVES[name] for name in readers if name != "simulator"] + [MONITOR] * (observers > 0)
        params["simulator"]["expected_nodes"] = ",".join(readers)
        extra = {"simulator": self.sim_params, "model": self.model_params, "planner": self.planner_params}
        nodes = {name: _args(values, extra[name]) for name, values in params.items()}
        if self.record is not None:
            meta = {
                **asdict(self),
                "scenario_definition": load_scenario(self.scenario).as_dict(),
                "version": __version__,
            }
            nodes["recorder"] = _args({"output": self.record, "metadata_json": json.dumps(meta)}, [])
        if self.live_host is not None:
            nodes["live"] = _args({"host": self.live_host, "port": self.live_port}, [])
        enclave = (lambda name: ["--enclave", ENCLAVES[name]]) if self.keystore else (lambda name: [])
        return {name: [sys.executable, "-m", MODULES[name], *args, *enclave(name)] for name, args in nodes.items()}


def _args(params: dict[str, Any], extra: list[str]) -> list[str]:
    out = ["--ros-args"]
    for key, value in params.items():
        out += ["-p", f"{key}:={json.dumps(value)}"]  # JSON values are YAML, and strings stay strings
    for item in extra:
        out += ["-p", item]
    return out


NICENESS = {"simulator": 0, "model": 10, "planner": 10, "recorder": 5, "live": 15}
"""The simulator keeps the world's time: when the CPUs are busy, the thinking nodes yield to it, and the
live view to all of them."""


def _child_setup(niceness: int):
    def setup() -> None:
        """In the child: get SIGTERM when the launcher dies, however it dies; lower the priority."""
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        if niceness:
            os.nice(niceness)

    return setup


class _Monitor(Node):
    """The launcher's own view of the episode: the latched status and each node's latest diagnostics."""

    def __init__(self, context: Context) -> None:
        super().__init__("launcher", context=context)
        self.final: Any = None
        self.phase = ""
        self.diagnostics: dict[str, dict[str, str]] = {}
        # deep queues: a peer's messages in between must not push the final status out before it is taken
        self.create_subscription(EpisodeStatus, "/episode/status", self.on_status, QOS_LATCHED.with_depth(50))
        self.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, QOS_DEFAULT.with_depth(50))

    def on_status(self, msg: Any) -> None:
        self.phase = PHASES.get(msg.phase, "")
        if msg.outcome:
            self.final = msg

    def on_diagnostics(self, msg: Any) -> None:
        """Each node's newest value of every key (merged: a peer that publishes a few keys under a node's
        name hides those, not the rest)."""
        if msg.status:
            self.diagnostics.setdefault(msg.status[0].hardware_id, {}).update(values_of(msg))


def default_domain_id() -> int:
    raw = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(raw) if raw.isdigit() else os.getpid() % 100 + 1


class EpisodeLauncher:
    """Runs one episode; ``run()`` returns the summary or raises :class:`EpisodeFailedError`."""

    def __init__(self, config: EpisodeConfig, log_dir: Path | None = None, progress: bool = False) -> None:
        self.config = config
        self.progress = progress
        self.domain_id = config.domain_id if config.domain_id is not None else default_domain_id()
        self.log_dir = log_dir or Path(tempfile.mkdtemp(prefix="swarm-episode-"))
        self.children: dict[str, subprocess.Popen] = {}
        self.interrupted: int | None = None
        self.failures: list[dict[str, Any]] = []
        self.respawns: dict[str, int] = {}
        self.commands: dict[str, list[str]] = {}
        self._handled: set[subprocess.Popen] = set()

    def _start(self, observers: int) -> None:
        self.commands = self.config.node_commands(observers)
        for name in self.commands:
            self._spawn(name, "w")

    def _spawn(self, name: str, mode: str) -> None:
        env = self._env()
        with (self.log_dir / f"{name}.log").open(mode) as log:  # a respawned node appends to its log
            self.children[name] = subprocess.Popen(
                self.commands[name],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                preexec_fn=_child_setup(NICENESS[name]),
            )

    def _env(self) -> dict[str, str]:
        """The nodes' environment: this episode's domain, loopback discovery unless set, its security."""
        env = {**os.environ, "ROS_DOMAIN_ID": str(self.domain_id), "PYTHONUNBUFFERED": "1"}
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        return enforced(env, self.config.keystore)

    def _check_children(self) -> bool:
        """Handle the nodes that ended since the last check; True once the simulator ended cleanly."""
        for name, proc in list(self.children.items()):
            code = proc.poll()
            if code is None or (code == 0 and name != "simulator") or proc in self._handled:
                continue
            if name == "simulator" and code == 0:
                return True
            self._handled.add(proc)
            what = f"node '{name}' {exit_description(code)}"
            if name == "simulator" or code == 2:
                raise EpisodeFailedError(f"{what}: {self._log_tail(name)}")
            respawn = self.config.respawn and name in RESPAWNABLE and self.respawns.get(name, 0) < MAX_RESPAWNS
            failure = {"node": name, "exit": exit_description(code), "log_tail": self._log_tail(name)}
            if name not in VIEWERS:
                self.failures.append({**failure, "respawned": respawn})
            if respawn:
                self.respawns[name] = self.respawns.get(name, 0) + 1
                self._spawn(name, "a")
            print(
                f"swarm-infiltration run: {what}"
                + (f"; respawned ({self.respawns[name]} of {MAX_RESPAWNS})" if respawn else "; the episode goes on")
                + f": {failure['log_tail']}",
                file=sys.stderr,
                flush=True,
            )
        return False

    def _log_tail(self, name: str, lines: int = 5) -> str:
        text = (self.log_dir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        return " | ".join(text[-lines:])

    def stop_children(self, grace_s: float = 5.0) -> None:
        """SIGINT every child still running, then SIGKILL whatever has not exited after ``grace_s``."""
        for proc in self.children.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace_s
        for proc in self.children.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def run(self) -> dict[str, Any]:
        cfg = self.config
        ctx = Context(
            args=["--ros-args", "--enclave", MONITOR],
            discovery=DiscoveryConfig(
                self.domain_id, os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST").upper() or "LOCALHOST", ()
            ),
            env=enforced(os.environ, cfg.keystore),
        )
        monitor = _Monitor(ctx)
        progress = Progress(int(cfg.time_limit_s * TICKS_PER_SECOND), self.progress)
        if progress.enabled:
            # the line shows the newest state and drops the rest
            monitor.create_subscription(WorldState, "/swarm/state", progress.state, QOS_BEST_EFFORT_LATEST, raw=True)
        previous = {sig: signal.signal(sig, self._interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
        started = time.monotonic()
        wall_limit = START_TIMEOUT_S + cfg.time_limit_s * TICKS_PER_SECOND / cfg.rate_hz * 1.5 + 30.0
        try:
            self._start(observers=int(progress.enabled))
            while True:
                spin_once(monitor, timeout_sec=0.05)
                if self.interrupted is not None:
                    raise EpisodeInterruptedError(self.interrupted)
                if self._check_children():
                    break
                diagnostics = monitor.diagnostics
                progress.refresh(
                    time.monotonic(), monitor.phase, diagnostics.get("planner", {}), diagnostics.get("swarm_model", {})
                )
                if time.monotonic() - started > wall_limit:
                    raise EpisodeFailedError(f"no outcome after {wall_limit:.0f} s")
            end = time.monotonic() + 3.0
            while monitor.final is None and time.monotonic() < end:
                spin_once(monitor, timeout_sec=0.05)
            if monitor.final is None:
                raise EpisodeFailedError(f"the simulator ended without an outcome: {self._log_tail('simulator')}")
            recorder = self.children.get("recorder")
            if recorder is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):  # stopped below, whatever it does
                    recorder.wait(timeout=10.0)
            end = time.monotonic() + 0.5
            while time.monotonic() < end:  # the planner's and model's last diagnostics
                spin_once(monitor, timeout_sec=0.05)
            summary = self.summary(monitor)
            lost = [f for f in self.failures if not f["respawned"]]
            if lost:
                raise EpisodeFailedError(
                    f"node '{lost[0]['node']}' {lost[0]['exit']} and was not respawned; the episode ended: "
                    f"{summary['outcome']} at tick {summary['ticks']}",
                    summary,
                )
            return summary
        finally:
            progress.close()
            self.stop_children()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            ctx.shutdown()

    def _interrupt(self, signum: int, _frame: object) -> None:
        self.interrupted = signum

    def summary(self, monitor: _Monitor) -> dict[str, Any]:
        cfg, final = self.config, monitor.final
        sim = monitor.diagnostics.get("simulator", {})
        planner = monitor.diagnostics.get("planner", {})
        model = monitor.diagnostics.get("swarm_model", {})

        def number(values: dict[str, str], key: str) -> float | None:
            try:
                return float(values[key])
            except (KeyError, ValueError):  # absent, or not a number (a peer can publish any diagnostics)
                return None

        observe = episode_settings(cfg.planner, cfg.sensing_settings()[0] != "off")["observe_ticks"]
        return {
            "outcome": final.outcome,
            "time_to_target_s": final.elapsed_s if final.outcome == "reached" else None,
            "time_after_learning_s": (final.tick - observe) / TICKS_PER_SECOND if final.outcome == "reached" else None,
            "ticks": final.tick,
            "planner": cfg.planner,
            "scenario": cfg.scenario,
            "defenders": cfg.defenders,
            "seed": cfg.seed,
            "sensing": cfg.sensing_settings()[0],
            "decisions_per_s": number(planner, "decisions_per_s"),
            "naive_fallbacks": number(planner, "naive_fallbacks"),
            "planner_cycle_ms_p50": number(planner, "cycle_ms_p50"),
            "command_latency_ticks_p50": number(sim, "command_latency_ticks_p50"),
            "tick_rate_hz": number(sim, "rate_hz_achieved"),
            "tick_jitter_ms_p99": number(sim, "jitter_ms_p99"),
            "tick_overruns": number(sim, "overruns"),
            "model": {k: v for k, v in model.items()},
            "planner_status": {k: v for k, v in planner.items()},
            "simulator_status": {k: v for k, v in sim.items()},
            "record": cfg.record,
            "domain_id": self.domain_id,
            "node_failures": self.failures,
            "respawns": self.respawns,
            "version": __version__,
        }
