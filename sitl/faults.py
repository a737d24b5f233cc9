"""Fault injection: what can go wrong, when, and to which vehicle.

A fault is written either on the command line, ``KIND[:key=value,...]`` (for example
``link_loss:sysid=2,at=10,duration=5``), or as one JSON object per line of a faults file
(``{"kind": "motor", "sysid": 3, "at_s": 12, "motor": 0}``). Without ``at``/``at_s`` it happens at once
(when the line is read). Without ``sysid`` it hits every vehicle.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from typing import Any

from sitl.errors import FaultSpecError

#: link_loss: the vehicle neither hears nor talks; packet_loss: each datagram in or out is dropped with
#: probability rate; motor: one rotor stops; gps_glitch: the position
#: estimate jumps by offset_m; gust: a 1-cos wind gust of gust_m_s; crash: the vehicle's simulation
#: raises (a software crash), to show that the others fly on
KINDS = ("link_loss", "packet_loss", "motor", "gps_glitch", "gust", "crash")


@dataclass(frozen=True)
class Fault:
    """One injected fault. ``sysid`` None = every vehicle; ``at_s`` None = now (simulated seconds).

    ``sysid`` is the vehicle's number in the fleet (index + 1): its system id on a fleet of one MAVLink
    network; on several (``--network-size``) vehicle 251 is network 1's sysid 1 and is named 251 here."""

    kind: str
    sysid: int | None = None
    at_s: float | None = None
    #: how long it lasts (link_loss, gps_glitch, gust); motor and crash are for good
    duration_s: float = 5.0
    #: motor index 0-3 (ArduPilot quad-X order) for kind motor
    motor: int = 0
    #: GPS glitch offset, NED metres
    offset_m: tuple[float, float, float] = (5.0, 0.0, 0.0)
    #: gust peak wind, NED m/s (where the air moves to)
    gust_m_s: tuple[float, float, float] = (0.0, 6.0, 0.0)
    #: packet_loss: probability that a datagram (either way) is dropped
    rate: float = 0.1


_ALIASES = {"at": "at_s", "duration": "duration_s", "t": "at_s"}


def fault_from_dict(d: dict[str, Any]) -> Fault:
    """Build and validate a Fault from a mapping (JSON object or parsed CLI spec)."""
    if not isinstance(d, dict):
        raise FaultSpecError(f"a fault must be a JSON object, got {type(d).__name__}")
    d = {_ALIASES.get(k, k): v for k, v in d.items()}
    kind = d.pop("kind", None)
    if kind not in KINDS:
        raise FaultSpecError(f"unknown fault kind {kind!r}; choose from {', '.join(KINDS)}")
    fault = Fault(kind=kind)
    known = {"sysid", "at_s", "duration_s", "motor", "offset_m", "gust_m_s", "rate"}
    for key, value in d.items():
        if key not in known:
            raise FaultSpecError(f"fault {kind}: unknown field {key!r}")
        try:
            if key == "sysid":
                value = None if value in (None, "all") else int(value)
            elif key in ("offset_m", "gust_m_s"):
                value = tuple(float(x) for x in value)
                if len(value) != 3:
                    raise ValueError("needs 3 numbers")
            elif key == "motor":
                value = int(value)
                if not 0 <= value <= 3:
                    raise ValueError("motor is 0..3")
            else:
                value = float(value)
                if not math.isfinite(value) or value < 0:
                    raise ValueError("must be a finite number >= 0")
                if key == "rate" and value > 1:
                    raise ValueError("rate is a probability, 0..1")
        except (TypeError, ValueError) as exc:
            raise FaultSpecError(f"fault {kind}: bad {key}={value!r} ({exc})") from exc
        fault = replace(fault, **{key: value})
    return fault


def parse_fault_spec(spec: str) -> Fault:
    """Parse ``KIND[:key=value,...]``; vectors as ``offset_m=5/0/0``."""
    kind, _, rest = spec.partition(":")
    d: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise FaultSpecError(f"fault {spec!r}: expected key=value, got {item!r}")
        d[key.strip()] = value.split("/") if "/" in value else value.strip()
    return fault_from_dict(d)


def parse_fault_line(line: str) -> Fault | None:
    """One line of a faults file: a JSON object, or a CLI-style spec; blank and # lines give None."""
    line = line.strip()
    if not line or line.startswith("#"):
        return None
    if line.startswith("{"):
        try:
            return fault_from_dict(json.loads(line))
        except json.JSONDecodeError as exc:
            raise FaultSpecError(f"faults file: bad JSON line {line[:60]!r}: {exc}") from exc
    return parse_fault_spec(line)
