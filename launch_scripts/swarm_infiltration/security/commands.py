"""``swarm-infiltration keystore``: make a keystore for a secure graph, and enclaves in it (:mod:`.keystore`).

    swarm-infiltration keystore create DIR [--domain-id N]
    swarm-infiltration keystore enclave DIR NAME [NAME ...] [--publish TOPIC ...] [--subscribe TOPIC ...]
                                        [--node NODE]

``create`` makes the CA, the signed governance of domain N (``ROS_DOMAIN_ID``, else 0, as SROS2) and one
enclave per node of the graph with the graph's permissions (:data:`.policy.GRAPH`). ``enclave`` makes (or
remakes) more: a graph enclave's name alone gives it the graph's permissions; any other name needs the ROS topics
it may publish and subscribe to (the specification's wildcards allowed), and ``--node`` the node whose parameter
services it answers. Exit status 2 with one line naming the value for what cannot be made.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

MAX_DOMAIN_ID = 232


def _domain(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a domain id: expected an integer 0-232") from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise argparse.ArgumentTypeError(f"{value} is not a domain id: expected 0-{MAX_DOMAIN_ID}")
    return value


def add_parser(sub) -> None:
    parser = sub.add_parser("keystore", help="make a DDS Security keystore (SROS2 layout) and its enclaves")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=type(parser))
    create = verbs.add_parser("create", help="the CA, the governance and the graph's enclaves")
    create.add_argument("dir", type=Path)
    create.add_argument("--domain-id", type=_domain, help="the domain it governs (ROS_DOMAIN_ID, else 0)")
    enclave = verbs.add_parser("enclave", help="enclaves with their identities and permissions")
    enclave.add_argument("dir", type=Path)
    enclave.add_argument("names", nargs="+", metavar="NAME", help="a graph enclave (/planner, ...) or another name")
    enclave.add_argument("--publish", nargs="+", default=[], metavar="TOPIC", help="ROS topics it may publish")
    enclave.add_argument("--subscribe", nargs="+", default=[], metavar="TOPIC", help="ROS topics it may read")
    enclave.add_argument("--node", help="the node whose parameter services it answers")


def _grant(name: str, args: argparse.Namespace) -> Any:
    from swarm_infiltration.security.keystore import KeystoreError, enclave_name
    from swarm_infiltration.security.policy import GRAPH, Grant

    enclave_name(name)  # a name error before a missing grant's
    if args.publish or args.subscribe or args.node:
        return Grant(tuple(args.publish), tuple(args.subscribe), args.node)
    if name in GRAPH:
        return GRAPH[name]
    raise KeystoreError(
        f"enclave {name!r} is not one of the graph's ({', '.join(GRAPH)}): give its --publish and --subscribe topics"
    )


def keystore_command(args: argparse.Namespace) -> int:
    from swarm_infiltration.security.keystore import KeystoreError, create_enclave, create_graph_keystore
    from swarm_infiltration.security.policy import GRAPH

    try:
        if args.verb == "create":
            domain = args.domain_id
            if domain is None:
                try:
                    domain = _domain(os.environ.get("ROS_DOMAIN_ID") or "0")
                except argparse.ArgumentTypeError as exc:
                    raise KeystoreError(f"ROS_DOMAIN_ID: {exc}") from None
            create_graph_keystore(args.dir, domain)
            print(f"keystore {args.dir} (domain {domain}): enclaves {', '.join(GRAPH)}")
        else:
            for name in args.names:
                print(create_enclave(args.dir, name, _grant(name, args)))
    except KeystoreError as exc:
        print(f"swarm-infiltration keystore: error: {exc}", file=sys.stderr)
        return 2
    return 0


def add_secure_arguments(cmd: argparse.ArgumentParser) -> None:
    """``--secure`` and ``--keystore`` of the commands that start nodes (run, replay)."""
    cmd.add_argument(
        "--secure",
        action="store_true",
        help="DDS Security: every node in its enclave, Enforce (also when ROS_SECURITY_ENABLE=true)",
    )
    cmd.add_argument(
        "--keystore",
        type=Path,
        help="a secure run's keystore, made in a new or empty folder (ROS_SECURITY_KEYSTORE, else a temporary one)",
    )


def secure_keystore(args: argparse.Namespace, domain_id: int, enclaves: list[str]) -> Path | None:
    """The keystore of a secure run (``--secure``, ``--keystore`` or rcl's ``ROS_SECURITY_ENABLE=true``) with
    ``enclaves``, made or checked for ``domain_id``; None for a plain one. Raises UsageError where this binding
    cannot run secure and KeystoreError where the keystore does not fit."""
    import atexit
    import shutil
    import tempfile

    from swarm_infiltration.security.keystore import episode_keystore
    from swarm_msgs_py.runtime.security import plugins

    if not (args.secure or args.keystore or os.environ.get("ROS_SECURITY_ENABLE") == "true"):
        return None
    plugins()
    root = args.keystore or os.environ.get("ROS_SECURITY_KEYSTORE")
    if not root:  # a keystore for this run alone: its keys go with it
        root = tempfile.mkdtemp(prefix="swarm-keystore-")
        atexit.register(shutil.rmtree, root, ignore_errors=True)
    return episode_keystore(Path(root), domain_id, enclaves)


def secure_problem(args: argparse.Namespace, exc: Exception) -> str:
    """The one line that says why a secure run cannot start (``exc`` from :func:`secure_keystore`)."""
    from swarm_infiltration.security.keystore import KeystoreError

    option = "--keystore" if isinstance(exc, KeystoreError) and args.keystore else "--secure"
    return f"{option}: {exc}"
