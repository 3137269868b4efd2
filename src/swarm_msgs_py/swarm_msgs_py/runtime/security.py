"""DDS Security for a process's participant from rcl's variables, as an rclpy node reads them (rcl/security.c):

- ``ROS_SECURITY_ENABLE`` exactly ``true`` turns security on;
- ``ROS_SECURITY_STRATEGY`` ``Enforce`` makes a missing or unloadable enclave an error; anything else is
  Permissive, which warns and runs without security;
- the enclave is ``ROS_SECURITY_ENCLAVE_OVERRIDE``, else ``--ros-args --enclave /name``, else ``/``; its files are
  in ``$ROS_SECURITY_KEYSTORE/enclaves/<enclave>``.

The participant gets the DDS Security 1.1 properties that rmw_cyclonedds_cpp sets (``dds.sec.auth.*``,
``dds.sec.access.*``, ``dds.sec.crypto.*``) and USER_DATA ``enclave=<name>;``. The plugins are Cyclone DDS's
own, found beside the libddsc that the binding loaded (Debian puts them in ``libddsc0debian/`` there).
Enforce never runs unprotected: every failure is a :class:`UsageError` (one line, exit status 2).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from cyclonedds.qos import Policy

from swarm_msgs_py.runtime.arguments import UsageError
from swarm_msgs_py.runtime.binding import library_path

ENCLAVE_FILES = {
    "dds.sec.auth.identity_ca": "identity_ca.cert.pem",
    "dds.sec.auth.identity_certificate": "cert.pem",
    "dds.sec.auth.private_key": "key.pem",
    "dds.sec.access.permissions_ca": "permissions_ca.cert.pem",
    "dds.sec.access.governance": "governance.p7s",
    "dds.sec.access.permissions": "permissions.p7s",
}
"""Each security property and the enclave's file it names (SROS2's layout)."""

PLUGINS = {
    "auth": ("dds_security_auth", "init_authentication", "finalize_authentication"),
    "access": ("dds_security_ac", "init_access_control", "finalize_access_control"),
    "crypto": ("dds_security_crypto", "init_crypto", "finalize_crypto"),
}
ENCLAVE_OVERRIDE = "ROS_SECURITY_ENCLAVE_OVERRIDE"
SECURE_INSTALL = "install the secure mode as the README's 'Secure mode' says"

_log = logging.getLogger("swarm_msgs_py.security")


@dataclass(frozen=True)
class SecurityConfig:
    """One participant's enclave: its name and the folder of its files."""

    enclave: str
    directory: Path

    def policies(self) -> list[Policy.Property]:
        """The participant's DDS Security properties (file URIs and plugin libraries)."""
        files = [Policy.Property(key, f"file:{self.directory / name}") for key, name in ENCLAVE_FILES.items()]
        return files + [
            Policy.Property(f"dds.sec.{kind}.library.{field}", value)
            for kind, path, init, finalize in plugins()
            for field, value in (("path", path), ("init", init), ("finalize", finalize))
        ]


def plugins() -> list[tuple[str, str, str, str]]:
    """Each plugin's kind, library file, init and finalize functions; a UsageError where one is missing."""
    folder = library_path().parent
    out = []
    for kind, (name, init, finalize) in PLUGINS.items():
        candidates = [folder / f"lib{name}.so", *sorted(folder.glob(f"libddsc*/lib{name}.so"))]
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise UsageError(
                f"DDS Security plugin lib{name}.so is not beside {library_path()}: this cyclonedds binding "
                f"cannot run secure; {SECURE_INSTALL}"
            )
        out.append((kind, str(found), init, finalize))
    return out


def security_from_env(enclave: str | None, env: Mapping[str, str] | None = None) -> SecurityConfig | None:
    """The enclave this process must run in, or None to run without security (off, or Permissive and missing)."""
    env = os.environ if env is None else env
    if env.get("ROS_SECURITY_ENABLE", "") != "true":
        return None
    enforce = env.get("ROS_SECURITY_STRATEGY", "") == "Enforce"
    name = env.get(ENCLAVE_OVERRIDE) or enclave or "/"
    keystore = env.get("ROS_SECURITY_KEYSTORE", "")
    directory = Path(keystore) / "enclaves" / name.lstrip("/")
    missing = [f for f in ENCLAVE_FILES.values() if not (directory / f).is_file()] if keystore else ["the keystore"]
    if not missing:
        return SecurityConfig(name, directory)
    problem = (
        "ROS_SECURITY_KEYSTORE is not set"
        if not keystore
        else f"enclave {name!r} of keystore {keystore!r} lacks {', '.join(missing)} (in {directory})"
    )
    if enforce:
        raise UsageError(f"security is enabled with ROS_SECURITY_STRATEGY=Enforce but {problem}")
    _log.warning("running without security (ROS_SECURITY_STRATEGY is Permissive): %s", problem)
    return None


def enforced(env: Mapping[str, str], keystore: str | Path | None) -> dict[str, str]:
    """A copy of ``env`` that runs a process in the keystore at ``keystore`` under Enforce, its enclave from its
    own ``--enclave`` argument (any ``ROS_SECURITY_ENCLAVE_OVERRIDE`` dropped); ``env`` as it is for None."""
    out = dict(env)
    if keystore is not None:
        out.pop(ENCLAVE_OVERRIDE, None)
        out.update(ROS_SECURITY_ENABLE="true", ROS_SECURITY_STRATEGY="Enforce", ROS_SECURITY_KEYSTORE=str(keystore))
    return out
