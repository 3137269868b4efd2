"""``swarm-infiltration sweep``: the experiment campaign of paper 4.2 — every combination of scenario, number
of defenders and planner, repeated with seeds ``seed .. seed + repeats - 1`` (the same seeds for every
configuration, so the attacker's start bearing is paired across planners).

Each episode is a real node graph started through the launcher (``swarm-infiltration run``) in real time, on
a ROS domain of its own: the domain is claimed with an exclusive file lock on the machine that runs the
episode, so concurrent episodes, and concurrent sweeps, never hear each other. Monte Carlo episodes are
recorded and measured with ``report`` (DSS learning curves, HAS ellipse coverage) by the task itself, so a
cluster task returns a finished row. Rows are appended to ``OUT/results.csv`` as episodes finish; a rerun
with the same ``--out`` skips the episodes already there. An episode that fails (a node crashed, no
outcome) is run once more; each failed attempt is logged in ``OUT/sweeps.jsonl``. Episodes run in a local
process pool, or with ``--ray-address`` as Ray tasks on a cluster (one task per episode, reserving
``--cpus-per-episode`` CPUs).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

from attacker_planner.episode_graph import START_TIMEOUT_S, episode_settings
from attacker_planner.registry import planner as planner_spec
from swarm_infiltration.experiments.campaign_spec import Series
from swarm_infiltration.launch.launcher import assignment
from swarm_infiltration.recording.bag import read_recording
from swarm_infiltration.recording.report import report
from swarm_models.dss import VARIANTS
from swarm_models.quality import LEAD_SECONDS
from swarm_msgs_py import __version__
from swarm_sim.scenario import TICKS_PER_SECOND

RESULTS_FILE = "results.csv"
SWEEP_LOG = "sweeps.jsonl"
DOMAIN_IDS = range(101, 233)
"""Domains a sweep may claim: above those of the tests (1-100), below Cyclone DDS's port-mapping limit (232)."""
LEARNED = tuple(dict.fromkeys(name for variant in VARIANTS.values() for name in variant.learned))
"""Every parameter a DSS variant learns (r_s, r_a, r_c)."""
COLUMNS = [
    "key",
    "scenario",
    "defenders",
    "planner",
    "series",
    "params",
    "repeat",
    "seed",
    "outcome",
    "success",
    "ticks",
    "time_to_target_s",
    "time_after_learning_s",
    "decisions_per_s",
    "planner_cycle_ms_p50",
    "model_cycle_ms_p50",
    "model_cycles",
    "naive_fallbacks",
    "command_latency_ticks_p50",
    "tick_rate_hz",
    "tick_jitter_ms_p99",
    "tick_overruns",
    *(f"nse_final_{name}" for name in LEARNED),
    "learning_curve",
    "coverage_observed_mean",
    "coverage_1s_mean",
    "coverage_5s_mean",
    "coverage_13s_mean",
    "domain_id",
    "host",
    "wall_s",
    "version",
    "commit",
    "finished_at",
]


class SweepError(ValueError):
    """A results folder that cannot be resumed (one line, for the user)."""


class SweepInterruptedError(Exception):
    """The sweep was told to stop; its unfinished episodes run again when it is resumed."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of the campaign."""

    scenario: str
    defenders: int
    planner: str
    repeat: int
    seed: int
    rate_hz: float = 60.0
    time_limit_s: float = 300.0
    sim_params: tuple[str, ...] = ()
    model_params: tuple[str, ...] = ()
    planner_params: tuple[str, ...] = ()

    @property
    def params(self) -> dict[str, dict[str, Any]]:
        """The non-default parameters by node (``sim``, ``model``, ``planner``), values as YAML reads them."""
        return {node: dict(map(assignment, items)) for node, items in _given(self) if items}

    @property
    def series(self) -> str:
        """The planner and its non-default parameters: ``dss1_cem[planner.budget_ms=24]``; two settings of one
        planner are two series of the results and the plots."""
        items = [f"{node}.{k}={v}" for node, values in self.params.items() for k, v in sorted(values.items())]
        return self.planner + (f"[{','.join(items)}]" if items else "")

    @property
    def key(self) -> str:
        return f"{Path(self.scenario).stem}/{self.defenders}/{self.series}/{self.seed}"


def check_params(params: dict[str, list[str]]) -> None:
    """Refuse, with a ValueError, a parameter that the node it is given for does not declare."""
    from attacker_planner.planner_node import parameters as planner_parameters
    from swarm_models.model_node import parameters as model_parameters
    from swarm_sim.simulator_node import PARAMETERS as SIM_PARAMETERS

    declared = {
        "sim": [spec.name for spec in SIM_PARAMETERS],
        "model": [spec.name for spec in model_parameters()],
        "planner": [spec.name for spec in planner_parameters()],
    }
    for node, items in params.items():
        for item in items:
            name = item.partition(":=")[0]
            if name not in declared[node]:
                raise ValueError(
                    f"{node} parameter {item!r}: the {node} node has no parameter {name!r}; it has "
                    f"{', '.join(declared[node])}"
                )


def provenance() -> str:
    """The code that runs: the git commit of this checkout (``+dirty`` with uncommitted changes), or, for
    an installed package outside a checkout, its version (``0.1.0 (installed)``)."""
    root = Path(__file__).resolve().parents[3]  # <root>/launch_scripts/swarm_infiltration/experiments/
    if (root / ".git").exists() and (root / "launch_scripts").is_dir():
        try:
            commit = subprocess.run(
                ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10
            ).stdout.strip()
            dirty = subprocess.run(
                ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                check=True,
                timeout=10,
            ).stdout.strip()
            return commit + ("+dirty" if dirty else "")
        except (OSError, subprocess.SubprocessError):
            pass
    return f"{__version__} (installed)"


def plan_episodes(
    scenarios: Iterable[str],
    defenders: Iterable[int],
    series: Iterable[Series | str],
    repeats: int,
    seed: int,
    **common: Any,
) -> list[EpisodeSpec]:
    """The campaign in run order: repeat-major, so a campaign cut short still covers every configuration. A
    series is a planner's name or a :class:`Series` with its parameters."""
    chosen = [s if isinstance(s, Series) else Series(s) for s in series]
    return [
        EpisodeSpec(
            scenario,
            n,
            s.planner,
            r,
            seed + r,
            sim_params=s.sim_params,
            model_params=s.model_params,
            planner_params=s.planner_params,
            **common,
        )
        for r in range(repeats)
        for scenario in scenarios
        for n in defenders
        for s in chosen
    ]


@contextlib.contextmanager
def claimed_domain_id(lock_dir: Path | None = None) -> Iterator[int]:
    """Hold the first free ROS domain of :data:`DOMAIN_IDS` on this machine until the block ends."""
    folder = lock_dir or Path(tempfile.gettempdir()) / "swarm-infiltration-domains"
    folder.mkdir(parents=True, exist_ok=True)
    for domain in DOMAIN_IDS:
        handle = (folder / f"{domain}.lock").open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"every ROS domain {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} is in use on this machine")


def _number(value: Any) -> Any:
    return "" if value is None else value


def episode_row(spec: EpisodeSpec, summary: dict[str, Any], metrics: dict[str, Any]) -> dict[str, Any]:
    """The results row of one finished episode (every column of :data:`COLUMNS` but the bookkeeping)."""
    model = summary.get("model") or {}
    errors = metrics.get("dss_errors", {})
    coverage = metrics.get("has_coverage", {})
    sensed = summary.get("sensing", "off") != "off"
    observe_s = episode_settings(spec.planner, sensed)["observe_ticks"] / TICKS_PER_SECOND
    curve = {name: [[t - observe_s, nse] for t, nse in errors[name]["curve"]] for name in LEARNED if name in errors}
    return {
        "key": spec.key,
        "scenario": spec.scenario,
        "defenders": spec.defenders,
        "planner": spec.planner,
        "series": spec.series,
        "params": json.dumps(spec.params, sort_keys=True),
        "repeat": spec.repeat,
        "seed": spec.seed,
        "outcome": summary["outcome"],
        "success": int(summary["outcome"] == "reached"),
        "ticks": summary["ticks"],
        "time_to_target_s": _number(summary["time_to_target_s"]),
        "time_after_learning_s": _number(summary["time_after_learning_s"]),
        "decisions_per_s": _number(summary["decisions_per_s"]),
        "planner_cycle_ms_p50": _number(summary["planner_cycle_ms_p50"]),
        "model_cycle_ms_p50": model.get("cycle_ms_p50", ""),
        "model_cycles": model.get("cycles", ""),
        "naive_fallbacks": _number(summary["naive_fallbacks"]),
        "command_latency_ticks_p50": _number(summary["command_latency_ticks_p50"]),
        "tick_rate_hz": _number(summary["tick_rate_hz"]),
        "tick_jitter_ms_p99": _number(summary["tick_jitter_ms_p99"]),
        "tick_overruns": _number(summary["tick_overruns"]),
        **{f"nse_final_{name}": errors[name]["nse_final"] if name in errors else "" for name in LEARNED},
        "learning_curve": json.dumps(curve) if curve else "",
        "coverage_observed_mean": _number(coverage.get("observed_mean")),
        **{f"coverage_{s}s_mean": _number(coverage.get(f"predicted_{s}s_mean")) for s in LEAD_SECONDS},
        "version": summary["version"],
    }


_STOP: Any = None
"""In a local pool worker: the pool's stop event (see :func:`_init_worker`)."""


def _init_worker(stop: Any) -> None:
    """Pool worker set-up: the main process stops the episodes through ``stop``, not with signals."""
    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _launch(cmd: list[str], env: dict[str, str], stdout: Any, stderr: Any, wall_limit: float) -> int | None:
    """Run the launcher; its exit status, or None past ``wall_limit``. When the pool is stopped, or this
    task is cancelled (KeyboardInterrupt), the launcher gets SIGINT, which stops its nodes cleanly."""
    if _STOP is not None and _STOP.is_set():
        raise SweepInterruptedError
    proc = subprocess.Popen(cmd, env=env, stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + wall_limit
    try:
        while True:
            with contextlib.suppress(subprocess.TimeoutExpired):
                return proc.wait(timeout=0.5)
            if _STOP is not None and _STOP.is_set():
                raise SweepInterruptedError
            if time.monotonic() > deadline:
                return None
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run_episode(spec: EpisodeSpec, record_dir: str | None = None) -> dict[str, Any]:
    """Run one episode through the launcher on a claimed domain and return its row, or ``{"key", "error"}``;
    an episode that fails is tried once more, and the row lists the failed attempts (``failed_attempts``).

    This is the unit of work of both the local pool and a Ray cluster; it needs only this package installed
    on the machine that runs it. Monte Carlo episodes are always recorded (their model metrics come from the
    recording); the recording is kept in ``record_dir`` when one is given.
    """
    failed: list[dict[str, Any]] = []
    for attempt in (1, 2):
        row = _attempt(spec, record_dir)
        if "error" not in row:
            break
        failed.append({"attempt": attempt, **row})
    return {**row, "failed_attempts": failed}


def _given(spec: EpisodeSpec) -> list[tuple[str, tuple[str, ...]]]:
    return [("sim", spec.sim_params), ("model", spec.model_params), ("planner", spec.planner_params)]


def _attempt(spec: EpisodeSpec, record_dir: str | None) -> dict[str, Any]:
    started = time.monotonic()
    wall_limit = START_TIMEOUT_S + spec.time_limit_s * TICKS_PER_SECOND / spec.rate_hz * 1.5 + 120.0
    with claimed_domain_id() as domain, tempfile.TemporaryDirectory(prefix="swarm-sweep-") as tmp:
        folder = Path(record_dir) if record_dir else Path(tmp)
        record = folder / f"{spec.key.replace('/', '_')}.mcap"
        cmd = [
            *(sys.executable, "-m", "swarm_infiltration.cli", "run"),
            *("--scenario", spec.scenario, "--defenders", str(spec.defenders), "--planner", spec.planner),
            *("--seed", str(spec.seed), "--rate-hz", str(spec.rate_hz), "--time-limit-s", str(spec.time_limit_s)),
            *("--domain-id", str(domain), "--log-dir", str(Path(tmp) / "logs"), "--json"),
            *(f"--{node}-param={item}" for node, items in _given(spec) for item in items),
        ]
        learns = planner_spec(spec.planner).learns
        if learns or record_dir:
            cmd += ["--record", str(record)]
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
        out, err = Path(tmp) / "stdout", Path(tmp) / "stderr"
        with out.open("w") as stdout, err.open("w") as stderr:
            code = _launch(cmd, env, stdout, stderr, wall_limit)
        if code is None:
            return {"key": spec.key, "error": f"no result after {wall_limit:.0f} s"}
        if code != 0:
            lines = err.read_text().strip().splitlines() or [f"exit status {code}"]
            return {"key": spec.key, "error": lines[-1]}
        summary = json.loads(out.read_text())
        metrics = report(read_recording(str(record))) if learns else {}
    row = episode_row(spec, summary, metrics)
    row.update(
        domain_id=domain,
        host=socket.gethostname(),
        wall_s=round(time.monotonic() - started, 1),
        commit=provenance(),
        finished_at=datetime.now(UTC).isoformat(timespec="seconds"),
    )
    return row


class ResultsFile:
    """``OUT/results.csv``: one row per finished episode, appended and flushed as each episode finishes."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / RESULTS_FILE
        self.rows: list[dict[str, str]] = []
        if self.path.exists():
            with self.path.open(newline="") as stream:
                reader = csv.DictReader(stream)
                if reader.fieldnames is not None and reader.fieldnames != COLUMNS:
                    raise SweepError(
                        f"{str(self.path)!r} has other columns than this version writes; use another --out"
                    )
                self.rows = list(reader)

    @property
    def finished(self) -> set[str]:
        return {row["key"] for row in self.rows}

    def append(self, row: dict[str, Any]) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=COLUMNS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        self.rows.append({k: str(v) for k, v in row.items()})


def _local(pending: list[EpisodeSpec], record_dir: str | None, concurrency: int) -> Iterator[dict[str, Any]]:
    context = get_context("spawn")
    stop = context.Event()
    pool = ProcessPoolExecutor(concurrency, mp_context=context, initializer=_init_worker, initargs=(stop,))
    futures = {pool.submit(run_episode, spec, record_dir) for spec in pending}
    try:
        while futures:
            done, futures = wait(futures, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
    finally:
        stop.set()  # episodes still running stop their nodes; queued ones never start
        pool.shutdown(wait=True, cancel_futures=True)


def _ray(pending: list[EpisodeSpec], record_dir: str | None, address: str, cpus: float) -> Iterator[dict[str, Any]]:
    import ray

    ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=cpus, max_retries=0)(run_episode)
        refs = [task.remote(spec, record_dir) for spec in pending]
        try:
            while refs:
                done, refs = ray.wait(refs, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in refs:  # a running task gets KeyboardInterrupt, which stops its episode's nodes
                ray.cancel(ref)
    finally:
        ray.shutdown()


def sweep(
    specs: list[EpisodeSpec],
    out: Path,
    *,
    concurrency: int = 1,
    ray_address: str | None = None,
    cpus_per_episode: float = 1.0,
    keep_recordings: bool = False,
) -> tuple[int, int, list[str]]:
    """Run the episodes of ``specs`` not yet in ``out``; return (run, skipped, failure lines).

    Raises :class:`SweepInterruptedError` on SIGINT (or KeyboardInterrupt), after stopping the running
    episodes; the finished ones are in the results file already."""
    out.mkdir(parents=True, exist_ok=True)
    results = ResultsFile(out)
    finished = results.finished
    pending = [spec for spec in specs if spec.key not in finished]
    record_dir = None
    if keep_recordings:
        record_dir = str((out / "recordings").resolve())
        Path(record_dir).mkdir(exist_ok=True)
    with (out / SWEEP_LOG).open("a") as log:  # one line per invocation: what was asked, and when
        started = datetime.now(UTC).isoformat(timespec="seconds")
        episodes = [asdict(s) for s in specs]
        log.write(
            json.dumps({"started": started, "version": __version__, "commit": provenance(), "episodes": episodes})
        )
        log.write("\n")
    rows = (
        _ray(pending, record_dir, ray_address, cpus_per_episode)
        if ray_address
        else _local(pending, record_dir, concurrency)
    )
    failures: list[str] = []
    ran = 0
    with tqdm(total=len(pending), unit="episode", desc="sweep", file=sys.stderr, dynamic_ncols=True) as bar:
        try:
            for row in rows:
                ran += 1
                attempts = row.pop("failed_attempts", [])
                if attempts:
                    with (out / SWEEP_LOG).open("a") as log:
                        for failed in attempts:
                            log.write(json.dumps({"failed_attempt": failed}) + "\n")
                if "error" in row:
                    failures.append(f"{row['key']}: {row['error']}")
                else:
                    results.append(row)
                bar.set_postfix_str(f"{row['key']}: {row.get('outcome', 'failed')}")
                bar.update()
        except (KeyboardInterrupt, SweepInterruptedError):
            rows.close()  # stops the episodes still running
            raise SweepInterruptedError(f"interrupted after {ran} of {len(pending)} episodes") from None
    return ran, len(specs) - len(pending), failures
