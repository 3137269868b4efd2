"""Executing nodes: ``spin_once`` / ``spin`` (single-threaded, like rclpy's SingleThreadedExecutor) and
``run_node``, the ``main`` of every node executable: ``--help`` lists the node's parameters, usage errors
print one line on stderr and exit 2, SIGINT and SIGTERM end the node cleanly (exit 0, DDS entities deleted).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from collections.abc import Callable, Sequence

from threadpoolctl import threadpool_limits

from swarm_msgs_py.runtime import node as _node
from swarm_msgs_py.runtime.arguments import UsageError, parse_ros_arguments
from swarm_msgs_py.runtime.parameters import ParameterSpec

MAX_BLOCK_NS = 50_000_000
"""Longest single wait, so that a signal is handled within 50 ms even when nothing else happens."""


def spin_once(node: _node.Node | None = None, timeout_sec: float | None = None) -> None:
    """Wait until a timer is due, a sample arrives or ``timeout_sec`` passes, then run what is ready.

    Timers run first: a simulator tick is never delayed behind a queue of incoming messages.
    """
    ctx = node.context if node is not None else _node.default_context()
    now = time.monotonic_ns()
    timers = [t for n in ctx.nodes for t in n.timers if not t.cancelled]
    limit = MAX_BLOCK_NS if timeout_sec is None else min(MAX_BLOCK_NS, max(0, int(timeout_sec * 1e9)))
    if timers:
        limit = min(limit, max(0, min(t.next_call_ns for t in timers) - now))
    if limit > 0:
        ctx.waitset.wait(limit)
    now = time.monotonic_ns()
    for timer in timers:
        timer.fire_if_due(now)
    for n in list(ctx.nodes):
        for sub in (*n.subscriptions, *n.services):
            sub.take_and_dispatch()


def spin(node: _node.Node | None = None, until: Callable[[], bool] | None = None) -> None:
    """Spin until a stop is requested (SIGINT, SIGTERM, ``Context.request_stop``) or ``until()`` is true."""
    ctx = node.context if node is not None else _node.default_context()
    while ctx.ok and not ctx.stop_requested and not (until is not None and until()):
        spin_once(node)


def _help_parser(prog: str, description: str, parameters: Sequence[ParameterSpec]) -> argparse.ArgumentParser:
    lines = "\n".join(f"  {spec.help_line()}" for spec in parameters)
    return argparse.ArgumentParser(
        prog=prog,
        description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=(
            f"parameters (--ros-args -p NAME:=VALUE, or --params-file FILE):\n{lines}\n"
            "  use_sim_time (default False; a boolean): follow /clock instead of the wall clock\n\n"
            "ROS arguments: --ros-args [-p NAME:=VALUE] [--params-file FILE] [-r __node:=NAME] "
            "[-r __ns:=/NS] [-r FROM:=TO] [--log-level LEVEL]"
        ),
        exit_on_error=False,
    )


def run_node(
    factory: Callable[[], _node.Node],
    *,
    prog: str,
    description: str,
    parameters: Sequence[ParameterSpec] = (),
    args: list[str] | None = None,
) -> int:
    """Parse arguments, create the context and the node, spin until asked to stop; return the exit status.

    Every node's numpy and scipy run on one BLAS thread: a node is one thread of work among the episode's
    processes, and BLAS threads that spin for tiny matrices (HAS's ARIMA fits) only take CPU from the others
    (an ARIMA update's p90 went from 783 to 179 ms on 2 busy cores)."""
    argv = sys.argv[1:] if args is None else args
    try:
        ros = parse_ros_arguments(argv)
        parser = _help_parser(prog, description, parameters)
        extra = parser.parse_known_args(ros.user_args)[1]
        if extra:
            raise UsageError(f"unrecognized argument {extra[0]!r}: node options go after --ros-args")
    except argparse.ArgumentError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        ctx = _node.init(argv)
        signal.signal(signal.SIGINT, lambda *_: ctx.request_stop())
        signal.signal(signal.SIGTERM, lambda *_: ctx.request_stop())
        threadpool_limits(limits=1)
        node = factory()
        node.check_undeclared_overrides()
        node.start_parameter_services()
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        _node.shutdown()
        return 2
    try:
        spin(node)
    finally:
        code = ctx.exit_code
        _node.shutdown()
    return code
