"""Our nodes in DDS Security (issue "A graph no stranger can join", part 2): rcl's security variables read as
rclpy reads them (swarm_msgs_py.runtime.security), ``--ros-args --enclave``, an episode's keystore made or
checked for its domain, and Enforce failing in one line with exit status 2, never running unprotected.

The episodes themselves, secure against strangers and a real ROS 2, are in tests/test_secure_episode.py."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarm_infiltration.security.keystore import KeystoreError, create_graph_keystore, episode_keystore
from swarm_msgs_py.runtime import UsageError
from swarm_msgs_py.runtime import security as sec
from swarm_msgs_py.runtime.arguments import parse_ros_arguments

ENFORCE = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce"}


@pytest.fixture(scope="module")
def keystore(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("secure") / "ks"
    create_graph_keystore(root, 7)
    return root


def test_security_is_on_only_when_rcl_says_true_and_the_enclave_comes_from_override_then_argument(keystore):
    for value in ("", "false", "True", "1"):
        assert sec.security_from_env("/planner", {**ENFORCE, "ROS_SECURITY_ENABLE": value}) is None
    env = {**ENFORCE, "ROS_SECURITY_KEYSTORE": str(keystore)}
    config = sec.security_from_env("/planner", env)
    assert config.enclave == "/planner" and config.directory == keystore / "enclaves/planner"
    override = sec.security_from_env("/planner", {**env, "ROS_SECURITY_ENCLAVE_OVERRIDE": "/simulator"})
    assert override.enclave == "/simulator" and override.directory == keystore / "enclaves/simulator"
    properties = {p.key: p.value for p in config.policies()} if _has_plugins() else {}
    for key, name in sec.ENCLAVE_FILES.items():
        assert not properties or properties[key] == f"file:{keystore / 'enclaves/planner' / name}"


def _has_plugins() -> bool:
    try:
        sec.plugins()
    except UsageError:
        return False
    return True


@pytest.mark.parametrize(
    ("enclave", "env", "says"),
    [
        ("/planner", {}, "ROS_SECURITY_KEYSTORE is not set"),
        ("/nobody", {"ROS_SECURITY_KEYSTORE": "{ks}"}, "enclave '/nobody' of keystore"),
        (None, {"ROS_SECURITY_KEYSTORE": "{ks}"}, "enclave '/' of keystore"),
    ],
)
def test_an_enclave_that_cannot_be_found_is_an_error_under_enforce_and_plain_under_permissive(
    keystore, enclave, env, says, caplog
):
    env = {k: v.format(ks=keystore) for k, v in env.items()}
    with pytest.raises(UsageError, match=says):
        sec.security_from_env(enclave, {**ENFORCE, **env})
    assert sec.security_from_env(enclave, {**ENFORCE, **env, "ROS_SECURITY_STRATEGY": "Permissive"}) is None
    assert "running without security" in caplog.text and says in caplog.text


def test_a_binding_without_the_security_plugins_is_named_with_how_to_install_them(monkeypatch, tmp_path):
    monkeypatch.setattr(sec, "library_path", lambda: tmp_path / "libddsc.so")
    with pytest.raises(UsageError, match=f"libdds_security_auth.so is not beside {tmp_path}.*install the secure mode"):
        sec.plugins()
    (tmp_path / "libddsc0debian").mkdir()
    for name in ("auth", "ac", "crypto"):
        (tmp_path / "libddsc0debian" / f"libdds_security_{name}.so").write_bytes(b"")
    assert [Path(p[1]).parent.name for p in sec.plugins()] == ["libddsc0debian"] * 3


def test_the_enclave_argument_is_a_ros_name():
    assert parse_ros_arguments(["--ros-args", "--enclave", "/a/b"]).enclave == "/a/b"
    assert parse_ros_arguments(["--ros-args", "-e", "/planner"]).enclave == "/planner"
    with pytest.raises(UsageError, match="--enclave 'planner' is invalid"):
        parse_ros_arguments(["--ros-args", "--enclave", "planner"])


def test_an_episode_keystore_is_made_in_a_new_folder_and_checked_in_an_old_one(keystore, tmp_path):
    made = episode_keystore(tmp_path / "new", 9, ["/simulator", "/launcher"])
    assert made == (tmp_path / "new").resolve() and (made / "enclaves/launcher/permissions.p7s").is_file()
    assert episode_keystore(keystore, 7, ["/simulator"]) == keystore.resolve()
    with pytest.raises(KeystoreError, match="governs domain 7, not the episode's 8: run with --domain-id 7"):
        episode_keystore(keystore, 8, ["/simulator"])
    with pytest.raises(KeystoreError, match="has no enclave /robot: add it with 'swarm-infiltration keystore enclave"):
        episode_keystore(keystore, 7, ["/simulator", "/robot"])
    (tmp_path / "full").mkdir()
    (tmp_path / "full/notes.txt").write_text("x")
    with pytest.raises(KeystoreError, match="is not a keystore: expected one, or a new or empty folder"):
        episode_keystore(tmp_path / "full", 7, ["/simulator"])


def run(args: list[str], pythonpath: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "swarm_infiltration.cli", "run", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env={**os.environ, "PYTHONPATH": pythonpath})


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--keystore", "{ks}", "--domain-id", "8"], "--keystore: keystore '{ks}' governs domain 7"),
        (["--secure", "--domain-id", "7", "--keystore", "{tmp}/full"], "is not a keystore"),
    ],
)
def test_a_secure_run_whose_keystore_does_not_fit_says_why_in_one_line_with_status_2(
    keystore, tmp_path, args, says, secure_pythonpath
):
    (tmp_path / "full").mkdir()
    (tmp_path / "full/notes.txt").write_text("x")
    proc = run([a.format(ks=keystore, tmp=tmp_path) for a in args], secure_pythonpath)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert says.format(ks=keystore.resolve()) in proc.stderr, proc.stderr


def test_a_secure_run_on_the_plain_binding_says_it_cannot_run_secure_and_how_to_install_it(tmp_path):
    if _has_plugins():
        pytest.skip("this interpreter's cyclonedds binding has the security plugins")
    proc = run(["--secure", "--keystore", str(tmp_path / "ks")], "")
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "--secure: DDS Security plugin libdds_security_auth.so is not beside" in proc.stderr
    assert "install the secure mode" in proc.stderr and not (tmp_path / "ks").exists()
