"""/diagnostics for every node: a diagnostic_msgs/DiagnosticArray built from plain values, and the running
statistics (cycle times, jitter) that the nodes report there."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from swarm_msgs_py.convert import header
from swarm_msgs_py.runtime import message_type

DiagnosticArray = message_type("diagnostic_msgs/msg/DiagnosticArray")
DiagnosticStatus = message_type("diagnostic_msgs/msg/DiagnosticStatus")
KeyValue = message_type("diagnostic_msgs/msg/KeyValue")
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def _text(value: Any) -> str:
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def diagnostic_array(stamp_ns: int, name: str, values: dict[str, Any], level: int = OK, message: str = "") -> Any:
    """One DiagnosticStatus named ``name`` (hardware_id = the node) with ``values`` as key/value strings."""
    status = DiagnosticStatus(
        level=level,
        name=name,
        message=message or ("ok" if level == OK else "degraded"),
        hardware_id=name.split(":")[0],
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=header(stamp_ns), status=[status])


def values_of(array: Any) -> dict[str, str]:
    """Key/value pairs of the first status of a DiagnosticArray (for tests and reports)."""
    return {kv.key: kv.value for kv in array.status[0].values}


class RollingStats:
    """The last ``size`` samples of a quantity (cycle time, jitter): median, p99, max, mean."""

    def __init__(self, size: int = 600) -> None:
        self.samples: deque[float] = deque(maxlen=size)
        self.count = 0

    def add(self, value: float) -> None:
        self.samples.append(value)
        self.count += 1

    def summary(self, prefix: str, scale: float = 1.0) -> dict[str, float]:
        if not self.samples:
            return {}
        data = np.asarray(self.samples) * scale
        return {
            f"{prefix}_p50": float(np.median(data)),
            f"{prefix}_p99": float(np.percentile(data, 99)),
            f"{prefix}_max": float(data.max()),
            f"{prefix}_mean": float(data.mean()),
        }
