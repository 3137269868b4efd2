"""``swarm-infiltration``: run an episode, replay or report a recording.

    swarm-infiltration run [--planner PLANNER] [--scenario easy|medium|hard|FILE] [--defenders N]
                           [--seed N] [--record FILE] [--rate-hz R] [--time-limit-s T] [--respawn] [--json]
                           [--sensing off|perfect|field] [--sensing-sigma-px PX ...] [--metres-per-px M]
    swarm-infiltration replay FILE [--rate R]
    swarm-infiltration report FILE [--json] [--png OUT]
    swarm-infiltration sweep --out DIR [--campaign FILE] [--scenarios ...] [--defenders ...] [--planners ...]
                             [--repeats N] [--seed N] [--concurrency N | --ray-address ADDR] [--keep-recordings]
                             [--sim-param|--model-param|--planner-param NAME:=VALUE ...]
    swarm-infiltration plot DIR
    swarm-infiltration scenario (--random [--seed S] | easy|medium|hard|FILE) [--out FILE]
    swarm-infiltration keystore create DIR [--domain-id N]
    swarm-infiltration keystore enclave DIR NAME ... [--publish TOPIC ...] [--subscribe TOPIC ...] [--node NODE]

Exit status: 0 when the command ran (whatever the episode's outcome), 2 for usage errors, 1 when a node
failed (for ``sweep``: when an episode failed twice), 130 on SIGINT and 143 on SIGTERM after every node has
stopped (a sweep resumes when rerun).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from importlib import import_module
from pathlib import Path

from attacker_planner.registry import DEFAULT_PLANNER, planners
from swarm_infiltration import scenarios
from swarm_infiltration.rl import agents as rl_agents
from swarm_infiltration.security import commands as keystores
from swarm_sim.scenario import ScenarioError, load_scenario
from swarm_sim.sensing import SENSING_MODES

COMMANDS = {
    "replay": ("swarm_infiltration.recording.replay", "replay_command"),
    "report": ("swarm_infiltration.recording.report", "report_command"),
    "trace": ("swarm_infiltration.recording.trace", "trace_command"),
    "plot": ("swarm_infiltration.experiments.plots", "plot_command"),
    "scenario": ("swarm_infiltration.scenarios", "scenario_command"),
    "render": ("swarm_infiltration.recording.animate", "render_command"),
    "rl": ("swarm_infiltration.rl.agents", "rl_command"),
    "keystore": ("swarm_infiltration.security.commands", "keystore_command"),
}
"""Each command's module and function, imported only when that command runs (matplotlib, statsmodels and the
numba kernels take seconds to load; a usage error or a report should not wait for them)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if value < 0 or (kind is float and value == 0):
            raise argparse.ArgumentTypeError(
                f"{text!r} is out of range: expected a {'positive' if kind is float else 'non-negative'} number"
            )
        return value

    return parse


def _assignment(text: str) -> str:
    if ":=" not in text or text.startswith(":="):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected NAME:=VALUE")
    return text


def _param_arguments(cmd: argparse.ArgumentParser, what: str = "") -> None:
    for node in ("sim", "model", "planner"):
        cmd.add_argument(
            f"--{node}-param",
            action="append",
            default=[],
            type=_assignment,
            metavar="NAME:=VALUE",
            help=f"extra parameter for the {node} node{what} (repeatable)",
        )


def _sensing_arguments(cmd: argparse.ArgumentParser) -> None:
    cmd.add_argument(
        "--sensing",
        choices=SENSING_MODES,
        help="the model and planner take what the attacker senses (ARCHITECTURE.md 11), not /swarm/state: "
        "a profile (off; perfect when a --sensing-* option is given)",
    )
    for name, (kind, text) in SENSING_OPTIONS.items():
        cmd.add_argument(f"--sensing-{name.replace('_', '-')}", type=kind, help=f"{text} (the profile's)")
    cmd.add_argument(
        "--metres-per-px", type=_positive_finite, default=1.0, help="metres of the robot-style topics per px (1)"
    )


def _sensing_of(args: argparse.Namespace) -> tuple[str, dict[str, object]]:
    """The sensing mode and the overrides the options give (a --sensing-* option alone means perfect)."""
    overrides = {name: getattr(args, f"sensing_{name}") for name in SENSING_OPTIONS}
    given = any(value is not None for value in overrides.values())
    return args.sensing or ("perfect" if given else "off"), overrides


def _finite(text: str, positive: bool) -> float:
    """``text`` as a finite number, > 0 (``positive``) or >= 0; ArgumentTypeError naming it otherwise."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        expected = "a positive number" if positive else "a finite number >= 0"
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected {expected}")
    return value


def _non_negative_finite(text: str) -> float:
    return _finite(text, positive=False)


def _probability(text: str) -> float:
    value = _non_negative_finite(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected a probability in [0, 1]")
    return value


def _on_off(text: str) -> bool:
    if text not in ("on", "off"):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected on or off")
    return text == "on"


SENSING_OPTIONS = {
    "sigma_px": (_non_negative_finite, "position noise per axis, px"),
    "detection_probability": (_probability, "probability that a defender in range is detected"),
    "range_px": (_non_negative_finite, "sensing range around the attacker, px (0: unlimited)"),
    "rate_hz": (_non_negative_finite, "sensor frames per second (0: every tick)"),
    "latency_ms": (_non_negative_finite, "latency of a frame, ms"),
    "identities": (_on_off, "detections keep their identities: on or off"),
}


def _live_arguments(cmd: argparse.ArgumentParser) -> None:
    cmd.add_argument("--live", action="store_true", help="serve a live view to Foxglove (ws://HOST:PORT)")
    cmd.add_argument("--live-host", default="127.0.0.1", help="address of the live view (127.0.0.1)")
    cmd.add_argument("--live-port", type=_port, default=8765, help="TCP port of the live view (8765)")


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected a TCP port in [0, 65535]")
    return value


def _positive_finite(text: str) -> float:
    return _finite(text, positive=True)


def parser() -> argparse.ArgumentParser:
    top = _Parser(prog="swarm-infiltration", description=__doc__.splitlines()[0])
    sub = top.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run one episode as a node graph and print its outcome")
    run.add_argument("--scenario", default="medium", help="easy, medium, hard or a YAML scenario file (medium)")
    run.add_argument("--defenders", type=_positive(int), default=60, help="number of defenders (60)")
    run.add_argument(
        "--planner",
        choices=tuple(planners()),
        default=DEFAULT_PLANNER,
        help=f"attacker, *_cem: sequence search ({DEFAULT_PLANNER})",
    )
    run.add_argument("--seed", type=_positive(int), default=0, help="episode seed (0)")
    run.add_argument("--record", metavar="FILE", help="record the episode to this MCAP file")
    run.add_argument("--rate-hz", type=_positive(float), default=60.0, help="simulator ticks per second (60)")
    run.add_argument("--time-limit-s", type=_positive(float), default=300.0, help="sim-time limit (300)")
    run.add_argument("--start-bearing-deg", type=float, help="attacker start bearing in [-90, 90] (random)")
    run.add_argument("--domain-id", type=_positive(int), help="ROS_DOMAIN_ID of the episode (from the environment)")
    run.add_argument("--log-dir", type=Path, help="folder for the nodes' logs (a temporary folder)")
    run.add_argument(
        "--respawn",
        action="store_true",
        help="restart a model or planner that crashes (at most 5 times each; the summary counts the restarts)",
    )
    _sensing_arguments(run)
    _param_arguments(run)
    run.add_argument("--json", action="store_true", help="print the summary as one JSON object (no status line)")
    _live_arguments(run)
    keystores.add_secure_arguments(run)
    replay = sub.add_parser("replay", help="republish a recording with its original timing")
    replay.add_argument("file")
    replay.add_argument("--rate", type=_positive(float), default=1.0, help="speed factor (1.0)")
    replay.add_argument("--domain-id", type=_positive(int))
    replay.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    _live_arguments(replay)
    keystores.add_secure_arguments(replay)
    report = sub.add_parser("report", help="outcome, timings and model quality of a recording")
    report.add_argument("file")
    report.add_argument("--json", action="store_true")
    report.add_argument("--png", metavar="OUT", help="draw the run to this PNG file")
    tracer = sub.add_parser("trace", help="what the model predicted before a capture against what happened")
    tracer.add_argument("file")
    tracer.add_argument("--leads", nargs="+", type=_positive(int), default=[15, 30, 60], metavar="TICKS")
    tracer.add_argument("--json", action="store_true")
    sweep = sub.add_parser("sweep", help="run a campaign of episodes; resumable (paper 4.2)")
    sweep.add_argument("--out", type=Path, required=True, help="results folder (resumed when it exists)")
    sweep.add_argument("--campaign", type=Path, metavar="FILE", help="a campaign spec file (YAML); options override it")
    sweep.add_argument("--scenarios", nargs="+", metavar="SCENARIO", help="(medium hard)")
    sweep.add_argument("--defenders", nargs="+", type=_positive(int), metavar="N", help="(60 120 240)")
    sweep.add_argument("--planners", nargs="+", choices=tuple(planners()), metavar="PLANNER", help="(all)")
    sweep.add_argument("--repeats", type=_positive(int), help="episodes per configuration (30)")
    sweep.add_argument("--seed", type=_positive(int), help="seed of the first repeat (0)")
    sweep.add_argument("--rate-hz", type=_positive(float), help="simulator ticks per second (60)")
    sweep.add_argument("--time-limit-s", type=_positive(float), help="sim-time limit (300)")
    sweep.add_argument("--concurrency", type=_positive(int), default=1, help="episodes at once, locally (1)")
    sweep.add_argument("--ray-address", metavar="ADDR", help="run the episodes as tasks on this Ray cluster")
    sweep.add_argument("--cpus-per-episode", type=_positive(float), default=1.0, help="Ray CPUs per task (1)")
    sweep.add_argument("--keep-recordings", action="store_true", help="keep each MCAP under DIR/recordings")
    _param_arguments(sweep, " of every episode; recorded in each row and part of its series")
    plot = sub.add_parser("plot", help="figures 5-9 and the results table of a sweep folder")
    plot.add_argument("folder", type=Path)
    scenarios.add_parser(sub)
    render = sub.add_parser("render", help="animate a recording to MP4 (with ffmpeg) or GIF")
    render.add_argument("file", help="MCAP recording")
    render.add_argument("--out", required=True, type=Path, help="run.mp4 or run.gif")
    render.add_argument("--fps", type=_positive_finite, default=30.0, help="frames per second of the animation (30)")
    render.add_argument("--speed", type=_positive_finite, default=2.0, help="sim seconds per animation second (2)")
    render.add_argument("--width", type=int, choices=range(64, 4097), metavar="PX", default=640, help="width (640)")
    rl_agents.add_parser(sub, _positive)
    keystores.add_parser(sub)
    return top


def run_command(args: argparse.Namespace) -> int:
    try:
        load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"swarm-infiltration run: error: --scenario: {exc}", file=sys.stderr)
        return 2
    if args.start_bearing_deg is not None and not -90.0 <= args.start_bearing_deg <= 90.0:
        print(
            f"swarm-infiltration run: error: --start-bearing-deg {args.start_bearing_deg:g} is out of range: "
            "expected [-90, 90]",
            file=sys.stderr,
        )
        return 2
    if args.record and not Path(args.record).resolve().parent.is_dir():
        print(f"swarm-infiltration run: error: --record {args.record!r}: folder does not exist", file=sys.stderr)
        return 2
    from swarm_infiltration.launch.launcher import (
        ENCLAVES,
        MONITOR,
        EpisodeConfig,
        EpisodeFailedError,
        EpisodeInterruptedError,
        EpisodeLauncher,
        default_domain_id,
    )
    from swarm_infiltration.security.keystore import KeystoreError
    from swarm_infiltration.view.live import live_port_problem, live_warning
    from swarm_msgs_py.runtime import UsageError

    problem = live_port_problem(args.live_host, args.live_port) if args.live else None
    if problem:
        print(f"swarm-infiltration run: error: {problem}", file=sys.stderr)
        return 2
    sensing, overrides = _sensing_of(args)
    if sensing == "off" and args.metres_per_px != 1.0:
        print(
            f"swarm-infiltration run: error: --metres-per-px {args.metres_per_px:g} needs --sensing perfect or field",
            file=sys.stderr,
        )
        return 2
    domain_id = args.domain_id if args.domain_id is not None else default_domain_id()
    try:
        keystore = keystores.secure_keystore(args, domain_id, [*ENCLAVES.values(), MONITOR])
    except (UsageError, KeystoreError) as exc:
        print(f"swarm-infiltration run: error: {keystores.secure_problem(args, exc)}", file=sys.stderr)
        return 2
    config = EpisodeConfig(
        scenario=args.scenario,
        defenders=args.defenders,
        planner=args.planner,
        seed=args.seed,
        rate_hz=args.rate_hz,
        time_limit_s=args.time_limit_s,
        start_bearing_deg=args.start_bearing_deg,
        record=str(Path(args.record).resolve()) if args.record else None,
        domain_id=domain_id,
        sim_params=args.sim_param,
        model_params=args.model_param,
        planner_params=args.planner_param,
        respawn=args.respawn,
        live_host=args.live_host if args.live else None,
        live_port=args.live_port,
        sensing=sensing,
        sensing_overrides=overrides,
        metres_per_px=args.metres_per_px,
        keystore=keystore and str(keystore),
    )
    live_warning("swarm-infiltration run", args)
    if args.log_dir:
        args.log_dir.mkdir(parents=True, exist_ok=True)
    try:
        summary = EpisodeLauncher(config, args.log_dir, progress=not args.json).run()
    except EpisodeInterruptedError as exc:
        print(f"swarm-infiltration run: episode stopped: {exc}", file=sys.stderr)
        return 128 + exc.signum
    except EpisodeFailedError as exc:
        if exc.summary is not None and args.json:
            print(json.dumps(exc.summary))
        print(f"swarm-infiltration run: episode failed: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
    return 0


def sweep_command(args: argparse.Namespace) -> int:
    from swarm_infiltration.experiments import sweep as sweeping
    from swarm_infiltration.experiments.campaign_spec import (
        DEFAULTS,
        OPTIONS,
        CampaignSpec,
        CampaignSpecError,
        Series,
        load_campaign,
    )

    try:
        spec = load_campaign(args.campaign) if args.campaign else CampaignSpec({}, ())
    except CampaignSpecError as exc:
        print(f"swarm-infiltration sweep: error: --campaign {exc}", file=sys.stderr)
        return 2
    given = {key: getattr(args, key) for key in OPTIONS if getattr(args, key) is not None}
    options = {**DEFAULTS, **spec.options, **given}
    for scenario in options["scenarios"]:
        try:
            load_scenario(scenario)
        except ScenarioError as exc:
            print(f"swarm-infiltration sweep: error: --scenarios: {exc}", file=sys.stderr)
            return 2
    if options["repeats"] == 0 or args.concurrency == 0 or 0 in options["defenders"]:
        print("swarm-infiltration sweep: error: --repeats, --concurrency and --defenders must be >= 1", file=sys.stderr)
        return 2
    if args.ray_address:
        try:
            import ray  # noqa: F401
        except ImportError:
            print(
                "swarm-infiltration sweep: error: --ray-address needs Ray: pip install 'swarm-infiltration[ray]'",
                file=sys.stderr,
            )
            return 2
    chosen = [Series(name) for name in args.planners] if args.planners else list(spec.series)
    extra = (tuple(args.sim_param), tuple(args.model_param), tuple(args.planner_param))
    series = [s.with_params(*extra) for s in chosen or [Series(name) for name in planners()]]
    try:
        for one in series:
            sweeping.check_params(one.params)
    except ValueError as exc:
        print(f"swarm-infiltration sweep: error: {exc}", file=sys.stderr)
        return 2
    specs = sweeping.plan_episodes(
        options["scenarios"],
        options["defenders"],
        series,
        options["repeats"],
        options["seed"],
        rate_hz=options["rate_hz"],
        time_limit_s=options["time_limit_s"],
    )
    received: list[int] = []

    def interrupt(signum: int, _frame: object) -> None:  # also when started in the background
        received.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)
    try:
        ran, skipped, failures = sweeping.sweep(
            specs,
            args.out,
            concurrency=args.concurrency,
            ray_address=args.ray_address,
            cpus_per_episode=args.cpus_per_episode,
            keep_recordings=args.keep_recordings,
        )
    except sweeping.SweepError as exc:
        print(f"swarm-infiltration sweep: error: {exc}", file=sys.stderr)
        return 2
    except sweeping.SweepInterruptedError as exc:
        print(f"swarm-infiltration sweep: {exc}; the same command resumes it", file=sys.stderr)
        return 128 + (received[0] if received else signal.SIGINT)
    for line in failures:
        print(f"swarm-infiltration sweep: episode failed: {line}", file=sys.stderr)
    print(
        f"{ran - len(failures)} episodes run, {skipped} already finished, {len(failures)} failed; "
        f"results in {args.out / sweeping.RESULTS_FILE}"
    )
    return 1 if failures else 0


def format_summary(s: dict) -> str:
    time_text = f"{s['time_to_target_s']:.2f} s" if s["time_to_target_s"] is not None else "-"
    lines = [
        f"outcome: {s['outcome']} after {s['ticks']} ticks (time to target: {time_text})",
        f"planner {s['planner']}, scenario {s['scenario']}, {s['defenders']} defenders, seed {s['seed']}",
    ]
    if s["decisions_per_s"] is not None:
        lines.append(
            f"decisions/s: {s['decisions_per_s']:.1f}; command latency p50: "
            f"{s['command_latency_ticks_p50']} ticks; tick rate {s['tick_rate_hz']} Hz"
        )
    if s["record"]:
        lines.append(f"recorded to {s['record']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.command == "run":
        return run_command(args)
    if args.command == "sweep":
        return sweep_command(args)
    module, function = COMMANDS[args.command]
    return getattr(import_module(module), function)(args)


if __name__ == "__main__":
    sys.exit(main())
