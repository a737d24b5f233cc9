"""What a show needs of each autopilot's parameters beyond its speeds, checked and set before flight.

Stock ArduPilot Copter 4.5 ignores LED_CONTROL unless NTF_LED_OVERRIDE = 1 (a dark show), hovers in
GUIDED for ever when the ground station goes quiet (FS_GCS_ENABLE = 0), and limits GUIDED
accelerations to WPNAV_ACCEL = 250 cm/s/s and WPNAV_ACCEL_Z = 100 cm/s/s, below what the show's
envelope allows (its position controller, PSC_*, takes its limits from these), and shapes its
target with jerk limits (PSC_JERK_XY, PSC_JERK_Z = 5 m/s/s/s) that lag a show's accelerations. Each need is read
from every vehicle; where one differs, the pre-flight sets it by PARAM_SET (confirmed by PARAM_VALUE,
reported as an event) unless the operator fixed it with ``--set-param`` or turned setting off, in
which case the vehicle is refused with a message naming the parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.links import Fleet
from shows.model import Show

#: FS_GCS_ENABLE values whose action lands where the vehicle is (5 = Land; ArduPilot 4.5)
GCS_FAILSAFE_LAND = 5
#: jerk limits of ArduPilot's position controller shaping a show needs, m/s^3 (4.5 defaults 5 and 5;
#: ranges 1-20 and 5-50). Measured on ArduPilot 4.5.7 SITL, the 3-drone two-word show: tracking RMS
#: 0.46 m at the defaults, 0.27 m at 10 / 20 (bench/ardupilot_compare.py, docs/sitl.md)
JERK_XY_M_S3 = 10.0
JERK_Z_M_S3 = 20.0


@dataclass(frozen=True)
class ParamNeed:
    """One parameter requirement: ``value`` exactly (``at_least`` False) or as a minimum."""

    name: str
    value: float
    at_least: bool
    why: str

    def met(self, got: float) -> bool:
        """Whether a vehicle's value satisfies the need."""
        if self.at_least:
            return got >= self.value - 0.5
        return abs(got - self.value) < 0.5


def accelerations(show: Show) -> tuple[float, float]:
    """(horizontal, vertical) acceleration the show's trajectories reach, m/s^2 (finite differences
    of 0.1 s samples, at least the envelope's limit for horizontal)."""
    t = np.arange(0.0, show.duration_s, 0.1)
    h, v = 0.0, 0.0
    if len(t) >= 3:
        _, vel, _ = show.sample_positions(t)
        acc = np.diff(vel, axis=1) / 0.1
        h = float(np.hypot(acc[..., 0], acc[..., 1]).max())
        v = float(np.abs(acc[..., 2]).max())
    return max(h, show.safety.max_accel_m_s2), v


def show_needs(show: Show, onboard: bool = False) -> list[ParamNeed]:
    """Every parameter requirement of ``show`` (ArduPilot Copter 4.5 names and units). ``onboard``: the
    vehicles fly the show themselves (Skybrush's firmware): their lights are their own (no
    NTF_LED_OVERRIDE), and one that loses the ground station flies on (FS_GCS_ENABLE 0)."""
    acc_xy, acc_z = accelerations(show)
    # ArduPilot accepts WPNAV_ACCEL 50..500 and WPNAV_ACCEL_Z 50..500 cm/s/s
    xy = min(500, max(50, math.ceil(acc_xy * 100.0 - 1e-6)))
    z = min(500, max(50, math.ceil(max(acc_z * 1.5, 1.0) * 100.0 - 1e-6)))
    link = [ParamNeed("FS_GCS_ENABLE", 0, False, "a vehicle flying its show onboard flies on when the ground "
                      "station is lost (as Skybrush's firmware is flown); it would land or RTL")] if onboard else [
        ParamNeed("NTF_LED_OVERRIDE", 1, False, "LED_CONTROL is ignored without it (a dark show)"),
        ParamNeed("FS_GCS_ENABLE", GCS_FAILSAFE_LAND, False, "a vehicle that loses the ground station must land "
                  "(0 hovers in GUIDED for ever)")]
    return link + [
        ParamNeed("WPNAV_ACCEL", xy, True, f"the show accelerates at up to {acc_xy:.1f} m/s^2 horizontally"),
        ParamNeed("WPNAV_ACCEL_Z", z, True, f"the show accelerates at up to {acc_z:.1f} m/s^2 vertically"),
        ParamNeed("PSC_JERK_XY", JERK_XY_M_S3, True, "its default 5 m/s^3 lags a show's changes of acceleration"),
        ParamNeed("PSC_JERK_Z", JERK_Z_M_S3, True, "its default 5 m/s^3 lags a show's vertical changes of acceleration"),
    ]


def apply_needs(fleet: Fleet, needs: list[ParamNeed], problems: dict[int, list[str]], set_them: bool,
                fixed: tuple[str, ...]) -> tuple[list[tuple[int, str, str]], list[str]]:
    """Read each need's parameter on every vehicle and set it where unmet (unless ``fixed`` or not
    ``set_them``: then the vehicle gets a problem naming the parameter). ``problems`` maps sysid to its
    problem list (vehicles not in it are skipped). Returns (events, warnings)."""
    events: list[tuple[int, str, str]] = []
    warnings: list[str] = []
    present = [s for s in problems]
    for need in needs:
        got = fleet.read_param(need.name)
        silent = [s for s in present if s not in got]
        if silent:
            for s in silent:
                problems[s].append(f"{need.name} not reported (PARAM_REQUEST_READ unanswered): {need.why}")
        bad = sorted(s for s in present if s in got and not need.met(got[s]))
        if not bad:
            continue
        want = f"{'>= ' if need.at_least else ''}{need.value:g}"
        if need.name in fixed or not set_them:
            how = "as --set-param set it" if need.name in fixed else f"give --set-param {need.name}={need.value:g}"
            for s in bad:
                problems[s].append(f"{need.name} = {got[s]:g}, needs {want}: {need.why} ({how})")
            continue
        failed = set(fleet.set_param(need.name, need.value, bad))
        for s in bad:
            if s in failed:
                problems[s].append(f"{need.name} = {got[s]:g}, needs {want}; PARAM_SET {need.name}={need.value:g} "
                                   f"{fleet.param_refusal(s, need.name)}")
            else:
                events.append((s, "param_set", f"{need.name} {got[s]:g} -> {need.value:g} ({need.why})"))
    return events, warnings
