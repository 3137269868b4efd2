"""``swarm-infiltration scenario``: write a scenario file, drawn at random or copied from a built-in one.

    swarm-infiltration scenario --random --seed S [--out FILE]
    swarm-infiltration scenario medium [--out FILE]

The file is YAML that ``--scenario FILE`` (run, sweep) accepts; it is validated on the way out like any
user file (:mod:`swarm_sim.scenario`, :mod:`swarm_sim.random_scenario`).
"""

from __future__ import annotations

import argparse
import sys

import yaml

from swarm_sim.random_scenario import random_scenario, random_scenario_data
from swarm_sim.scenario import ScenarioError, load_scenario


def add_parser(sub) -> None:
    parser = sub.add_parser("scenario", help="write a scenario file: a random one, or a copy of a built-in")
    parser.add_argument("source", nargs="?", help="easy, medium, hard or a scenario file to copy")
    parser.add_argument("--random", action="store_true", help="draw a scenario unlike the built-ins")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random scenario (0)")
    parser.add_argument("--out", help="file to write (standard output when left out)")


def scenario_command(args: argparse.Namespace) -> int:
    if args.random == (args.source is not None):
        print("swarm-infiltration scenario: error: give either --random or a scenario to copy", file=sys.stderr)
        return 2
    try:
        if args.random:
            random_scenario(args.seed)
            data = random_scenario_data(args.seed)
        else:
            data = load_scenario(args.source).as_dict()
    except ScenarioError as exc:
        print(f"swarm-infiltration scenario: error: {exc}", file=sys.stderr)
        return 2
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        with open(args.out, "w", encoding="utf-8") as out:
            out.write(text)
    except OSError as exc:
        print(f"swarm-infiltration scenario: error: --out {args.out!r}: {exc.strerror}", file=sys.stderr)
        return 2
    return 0
