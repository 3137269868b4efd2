"""Keystores for a secure graph (issue "A graph no stranger can join"), in SROS2's layout, so that our nodes and
any ROS 2 node (rcl's ``ROS_SECURITY_KEYSTORE``, ``ROS_SECURITY_ENCLAVE_OVERRIDE`` or ``--enclave``) load the same
files::

    DIR/public/ca.cert.pem               the keystore's CA (ECDSA P-256, DDS Security 1.1 section 9.3.1)
    DIR/public/identity_ca.cert.pem      -> ca.cert.pem    (it issues the enclaves' identities)
    DIR/public/permissions_ca.cert.pem   -> ca.cert.pem    (it signs the governance and the permissions)
    DIR/private/ca.key.pem               and identity_ca.key.pem, permissions_ca.key.pem -> ca.key.pem
    DIR/enclaves/governance.xml, governance.p7s
    DIR/enclaves/NAME/cert.pem, key.pem  the enclave's identity, subject CN=NAME
    DIR/enclaves/NAME/permissions.xml, permissions.p7s
    DIR/enclaves/NAME/identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s   (relative links)

Keys, certificates and the S/MIME signatures (detached, text/plain, SHA-256, as ``openssl smime -sign -text``
and SROS2 write them) are made with the ``cryptography`` library. The documents are :mod:`.policy`'s.
"""

from __future__ import annotations

import datetime
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import pkcs7
from cryptography.x509.oid import NameOID

from swarm_infiltration.security.policy import GRAPH, Grant, governance_xml, permissions_xml

CA_NAME = "sros2CA"
VALID_DAYS = 3650
"""How long certificates are valid, as SROS2's (from a day before they are made)."""
ENCLAVE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")
"""An enclave name: a fully qualified ROS name (rcl's rule for enclaves)."""


class KeystoreError(ValueError):
    """A keystore or enclave that cannot be made or used; the message names the value and what is accepted."""


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _certificate(
    subject: str, key: ec.EllipticCurvePrivateKey, issuer: x509.Certificate | None, issuer_key
) -> x509.Certificate:
    now = datetime.datetime.now(datetime.UTC)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)])
    builder = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name if issuer is None else issuer.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(days=1))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
    )
    constraints = x509.BasicConstraints(ca=issuer is None, path_length=1 if issuer is None else None)
    builder = builder.add_extension(constraints, critical=issuer is None)
    return builder.sign(issuer_key, hashes.SHA256())


def _write(path: Path, data: bytes, private: bool = False) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if private else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _link(target: Path, link: Path) -> None:
    """``link`` -> ``target``, relative, as SROS2 makes them."""
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(os.path.relpath(target, link.parent))


def _pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
    pkcs8, plain = serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    return key.private_bytes(serialization.Encoding.PEM, pkcs8, plain)


def sign(document: bytes, cert: x509.Certificate, key: ec.EllipticCurvePrivateKey) -> bytes:
    """``document`` S/MIME-signed by ``cert`` (detached, text/plain), as DDS Security loads governance and
    permissions."""
    builder = pkcs7.PKCS7SignatureBuilder().set_data(document).add_signer(cert, key, hashes.SHA256())
    return builder.sign(serialization.Encoding.SMIME, [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature])


def _is_keystore(root: Path) -> bool:
    return all(
        (root / p).is_file()
        for p in (
            "public/identity_ca.cert.pem",
            "public/permissions_ca.cert.pem",
            "private/identity_ca.key.pem",
            "private/permissions_ca.key.pem",
            "enclaves/governance.p7s",
        )
    )


def create_keystore(root: Path, domain_id: int) -> None:
    """Make a keystore at ``root`` (module docstring) whose governance covers ``domain_id``
    (one domain, as SROS2's keystores: the Cyclone DDS of ROS 2 Jazzy does not parse the specification's
    ``id_range``). Raises KeystoreError when ``root`` is already one, or is a file."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise KeystoreError(f"keystore {str(root)!r} is a file: expected a folder (new or empty)")
    if _is_keystore(root):
        raise KeystoreError(f"keystore {str(root)!r} exists already: expected a new or empty folder")
    key = _key()
    cert = _certificate(CA_NAME, key, None, key)
    _write(root / "public/ca.cert.pem", cert.public_bytes(serialization.Encoding.PEM))
    _write(root / "private/ca.key.pem", _pem_key(key), private=True)
    for role in ("identity_ca", "permissions_ca"):
        _link(root / "public/ca.cert.pem", root / f"public/{role}.cert.pem")
        _link(root / "private/ca.key.pem", root / f"private/{role}.key.pem")
    governance = governance_xml(domain_id)
    _write(root / "enclaves/governance.xml", governance)
    _write(root / "enclaves/governance.p7s", sign(governance, cert, key))


def _ca(root: Path, role: str) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    cert = x509.load_pem_x509_certificate((root / f"public/{role}.cert.pem").read_bytes())
    key = serialization.load_pem_private_key((root / f"private/{role}.key.pem").read_bytes(), None)
    return cert, key


def enclave_name(name: str) -> str:
    """``name`` when it is an enclave name (:data:`ENCLAVE`); a KeystoreError otherwise."""
    if not ENCLAVE.match(name):
        raise KeystoreError(f"enclave {name!r} is not an enclave name: expected a ROS name such as /planner")
    return name


def enclave_dir(root: Path, name: str) -> Path:
    """Where enclave ``name`` lives in the keystore at ``root`` (rcl's lookup: ``enclaves`` + the name)."""
    return Path(root) / "enclaves" / name.lstrip("/")


def keystore_domain(root: Path) -> int:
    """The domain id the keystore at ``root`` governs."""
    rule = ET.parse(Path(root) / "enclaves/governance.xml").getroot()
    return int(rule.findtext("domain_access_rules/domain_rule/domains/id"))


def create_enclave(root: Path, name: str, grant: Grant) -> Path:
    """Make (or remake) enclave ``name`` in the keystore at ``root``: its identity, issued by the identity CA,
    and its permissions on the keystore's domain (``grant``, everything else denied) signed by the permissions
    CA; its folder. Raises KeystoreError for a folder that is no keystore or a name that is no enclave name."""
    root = Path(root)
    if not _is_keystore(root):
        raise KeystoreError(f"keystore {str(root)!r} is not a keystore: expected a folder made by 'keystore create'")
    folder = enclave_dir(root, enclave_name(name))
    id_cert, id_key = _ca(root, "identity_ca")
    perm_cert, perm_key = _ca(root, "permissions_ca")
    key = _key()
    cert = _certificate(name, key, id_cert, id_key)
    _write(folder / "key.pem", _pem_key(key), private=True)
    _write(folder / "cert.pem", cert.public_bytes(serialization.Encoding.PEM))
    for role in ("identity_ca", "permissions_ca"):
        _link(root / f"public/{role}.cert.pem", folder / f"{role}.cert.pem")
    _link(root / "enclaves/governance.p7s", folder / "governance.p7s")
    document = permissions_xml(name, grant, keystore_domain(root), cert.not_valid_before_utc, cert.not_valid_after_utc)
    _write(folder / "permissions.xml", document)
    _write(folder / "permissions.p7s", sign(document, perm_cert, perm_key))
    return folder


def create_graph_keystore(root: Path, domain_id: int) -> None:
    """A new keystore at ``root`` for ``domain_id`` with one enclave per node of the graph (:data:`.policy.GRAPH`)."""
    create_keystore(root, domain_id)
    for name, grant in GRAPH.items():
        create_enclave(root, name, grant)


def episode_keystore(root: Path, domain_id: int, enclaves: list[str]) -> Path:
    """The keystore an episode on ``domain_id`` runs in, as an absolute path: made at ``root`` when that is a new
    or empty folder, else checked (it governs ``domain_id`` and has every one of ``enclaves``). Raises
    KeystoreError naming what does not fit."""
    root = Path(root).resolve()
    if not _is_keystore(root):
        if root.is_dir() and any(root.iterdir()):
            raise KeystoreError(f"keystore {str(root)!r} is not a keystore: expected one, or a new or empty folder")
        create_graph_keystore(root, domain_id)
        return root
    governed = keystore_domain(root)
    if governed != domain_id:
        raise KeystoreError(
            f"keystore {str(root)!r} governs domain {governed}, not the episode's {domain_id}: "
            f"run with --domain-id {governed}, or give a new folder"
        )
    missing = [name for name in enclaves if not (enclave_dir(root, name) / "permissions.p7s").is_file()]
    if missing:
        raise KeystoreError(
            f"keystore {str(root)!r} has no enclave {missing[0]}: add it with "
            f"'swarm-infiltration keystore enclave {root} {missing[0]}'"
        )
    return root
