"""What the runtime needs of the Cyclone DDS Python binding beyond its common API, the same on both bindings
it runs on: PyPI's ``cyclonedds`` 11.0.1 (the plain install) and 0.10.2 built against Debian's libddsc, whose
security plugins the secure mode needs (ARCHITECTURE.md section 3; issue "A graph no stranger can join").

0.10.2's binding has no ``idl.types.byte``, its raw take takes no state mask, and its readers and writers
have no matched-endpoint calls. Those calls are libddsc's public C API in both versions
(``dds_get_matched_subscriptions``, ``dds_get_matched_subscription_data``, ``dds_get_publication_matched_status``
and the publication side), so they are called here through ctypes on the library the binding itself loaded.
"""

from __future__ import annotations

import ctypes as ct
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

from cyclonedds._clayer import ddspy_take
from cyclonedds.core import InstanceState, SampleState, ViewState
from cyclonedds.idl import types as t
from cyclonedds.internal import dds_c_t, load_cyclonedds

OCTET: Any = getattr(t, "byte", t.uint8)
"""IDL ``octet`` (ROS ``byte``): 0.10.2's ``uint8`` is the same octet on the wire."""

ANY_STATE = SampleState.Any | ViewState.Any | InstanceState.Any
"""Every sample, view and instance state: what the runtime reads and takes."""


def _take_takes_mask() -> bool:
    """Whether this binding's ``ddspy_take`` is ``(reader, mask, n)`` (11.x) or ``(reader, n)`` (0.10.x)."""
    try:
        ddspy_take(0, ANY_STATE, 1)
    except TypeError:
        return False
    except Exception:
        return True
    return True


_MASKED_TAKE = _take_takes_mask()


def take_raw(reader: Any, n: int) -> list[tuple[bytes, Any]]:
    """Take up to ``n`` samples of any state from ``reader`` (a DataReader) as (CDR bytes, SampleInfo)."""
    taken = ddspy_take(reader._ref, ANY_STATE, n) if _MASKED_TAKE else ddspy_take(reader._ref, n)
    return [] if isinstance(taken, int) else taken


class _Endpoint(ct.Structure):
    """``dds_builtintopic_endpoint_t`` of dds.h (the same layout in 0.10 and 11)."""

    _fields_ = [
        ("key", ct.c_uint8 * 16),
        ("participant_key", ct.c_uint8 * 16),
        ("participant_instance_handle", ct.c_uint64),
        ("topic_name", ct.c_char_p),
        ("type_name", ct.c_char_p),
        ("qos", ct.c_void_p),
    ]


def _bind(lib: ct.CDLL, name: str, restype: Any, argtypes: list[Any]) -> Any:
    fn = getattr(lib, name)
    fn.restype, fn.argtypes = restype, argtypes
    return fn


_lib = load_cyclonedds()
_handles = ct.POINTER(ct.c_uint64)
_matched_subscriptions = _bind(_lib, "dds_get_matched_subscriptions", ct.c_int32, [ct.c_int32, _handles, ct.c_size_t])
_matched_publications = _bind(_lib, "dds_get_matched_publications", ct.c_int32, [ct.c_int32, _handles, ct.c_size_t])
_subscription_data = _bind(_lib, "dds_get_matched_subscription_data", ct.POINTER(_Endpoint), [ct.c_int32, ct.c_uint64])
_publication_data = _bind(_lib, "dds_get_matched_publication_data", ct.POINTER(_Endpoint), [ct.c_int32, ct.c_uint64])
_free_endpoint = _bind(_lib, "dds_builtintopic_free_endpoint", None, [ct.POINTER(_Endpoint)])
_qget_userdata = _bind(
    _lib, "dds_qget_userdata", ct.c_bool, [ct.c_void_p, ct.POINTER(ct.c_void_p), ct.POINTER(ct.c_size_t)]
)
_dds_free = _bind(_lib, "dds_free", None, [ct.c_void_p])
_publication_matched_status = _bind(
    _lib, "dds_get_publication_matched_status", ct.c_int32, [ct.c_int32, ct.POINTER(dds_c_t.publication_matched_status)]
)


class _DlInfo(ct.Structure):
    _fields_ = [("fname", ct.c_char_p), ("fbase", ct.c_void_p), ("sname", ct.c_char_p), ("saddr", ct.c_void_p)]


@cache
def library_path() -> Path:
    """The absolute path of the libddsc this process loaded (glibc's ``dladdr`` of one of its functions)."""
    info = _DlInfo()
    if not ct.CDLL(None).dladdr(ct.cast(_lib.dds_create_participant, ct.c_void_p), ct.byref(info)) or not info.fname:
        return Path(_lib._name)
    return Path(info.fname.decode()).resolve()


def _handles_of(call: Any, entity: Any) -> list[int]:
    count = call(entity._ref, None, 0)
    while count > 0:
        buffer = (ct.c_uint64 * count)()
        got = call(entity._ref, buffer, count)
        if got <= count:
            return list(buffer[: max(got, 0)])
        count = got
    return []


def matched_subscriptions(writer: Any) -> list[int]:
    """Instance handles of the readers matched with ``writer`` (empty on any error)."""
    return _handles_of(_matched_subscriptions, writer)


def matched_publications(reader: Any) -> list[int]:
    """Instance handles of the writers matched with ``reader`` (empty on any error)."""
    return _handles_of(_matched_publications, reader)


def _read(endpoint: Any, read: Callable[[_Endpoint], Any]) -> Any:
    """``read`` of a matched endpoint's description, which is then freed; None when it is not (or no longer)
    matched."""
    if not endpoint:
        return None
    try:
        return read(endpoint.contents)
    finally:
        _free_endpoint(endpoint)


def _user_data(endpoint: _Endpoint) -> bytes:
    value, size = ct.c_void_p(), ct.c_size_t()
    if not _qget_userdata(endpoint.qos, ct.byref(value), ct.byref(size)) or not value.value:
        return b""
    data = ct.string_at(value.value, size.value)
    _dds_free(value)
    return data


def subscription_user_data(writer: Any, handle: int) -> bytes | None:
    """USER_DATA of a reader matched with ``writer``, or None when that reader is not (or no longer) matched."""
    return _read(_subscription_data(writer._ref, handle), _user_data)


def publication_user_data(reader: Any, handle: int) -> bytes | None:
    """USER_DATA of a writer matched with ``reader``, or None when that writer is not (or no longer) matched."""
    return _read(_publication_data(reader._ref, handle), _user_data)


def subscription_keys(writer: Any) -> set[bytes]:
    """The GUIDs (16 bytes, a ROS gid) of the readers matched with ``writer`` now."""
    keys = (_read(_subscription_data(writer._ref, h), lambda e: bytes(e.key)) for h in matched_subscriptions(writer))
    return {key for key in keys if key is not None}


def subscription_count(writer: Any) -> int:
    """How many readers are matched with ``writer`` now (its publication-matched status)."""
    status = dds_c_t.publication_matched_status()
    return status.current_count if _publication_matched_status(writer._ref, ct.byref(status)) >= 0 else 0
