"""The vehicle's MAVLink parameters: ArduPilot names and units mapped onto ``VehicleConfig`` fields,
each with the range it accepts (ArduPilot Copter 4.5's documented ``@Range`` where it has one).

A PARAM_SET outside its range, not finite, or of a read-only parameter is refused the way ArduPilot
refuses a write: the value is kept, the answer is a PARAM_VALUE with the OLD value and a STATUSTEXT
"Param denied NAME: why" (it fits STATUSTEXT's 50 characters). An unknown name gets no answer at all, as in ArduPilot.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sitl.config import VehicleConfig
from sitl.errors import ParamRefused


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: the ``VehicleConfig`` field, the scale from its SI unit to the parameter's unit,
    and the accepted range in the parameter's unit (``source`` says whose range it is)."""

    field: str
    scale: float
    lo: float
    hi: float
    unit: str = ""
    source: str = "ArduPilot"


_AP, _OURS = "ArduPilot", "ours"

#: name -> spec; ranges in the parameter's (ArduPilot's) unit
PARAMS: dict[str, ParamSpec] = {
    "WPNAV_SPEED": ParamSpec("max_speed_xy_m_s", 100.0, 10, 2000, "cm/s"),
    "WPNAV_SPEED_UP": ParamSpec("max_speed_up_m_s", 100.0, 10, 1000, "cm/s"),
    "WPNAV_SPEED_DN": ParamSpec("max_speed_down_m_s", 100.0, 10, 500, "cm/s"),
    "WPNAV_ACCEL": ParamSpec("max_accel_xy_m_s2", 100.0, 50, 500, "cm/s/s"),
    "WPNAV_ACCEL_Z": ParamSpec("max_accel_z_m_s2", 100.0, 50, 500, "cm/s/s"),
    "PSC_JERK_XY": ParamSpec("max_jerk_xy_m_s3", 1.0, 1, 20, "m/s/s/s"),
    "PSC_JERK_Z": ParamSpec("max_jerk_z_m_s3", 1.0, 5, 50, "m/s/s/s"),
    "PILOT_SPEED_UP": ParamSpec("takeoff_speed_m_s", 100.0, 50, 500, "cm/s"),
    "LAND_SPEED": ParamSpec("land_speed_m_s", 100.0, 30, 200, "cm/s"),
    "LAND_ALT_LOW": ParamSpec("land_slow_alt_m", 100.0, 100, 10000, "cm"),
    "RTL_ALT": ParamSpec("rtl_alt_m", 100.0, 30, 300000, "cm"),
    "GUID_TIMEOUT": ParamSpec("guided_hold_timeout_s", 1.0, 0.1, 5, "s"),
    # not ArduPilot's: hold -> land after this long (0 = never, as ArduPilot)
    "FS_GUID_LAND": ParamSpec("guided_land_timeout_s", 1.0, 0, 60, "s", _OURS),
    "FS_GCS_ENABLE": ParamSpec("gcs_failsafe", 1.0, 0, 7),
    "FS_GCS_TIMEOUT": ParamSpec("gcs_timeout_s", 1.0, 2, 120, "s"),
    "FENCE_ENABLE": ParamSpec("fence_enable", 1.0, 0, 1),
    "FENCE_RADIUS": ParamSpec("fence_radius_m", 1.0, 30, 10000, "m"),
    "FENCE_ALT_MAX": ParamSpec("fence_alt_max_m", 1.0, 10, 1000, "m"),
    "BATT_CAPACITY": ParamSpec("battery_capacity_mah", 1.0, 1, 1_000_000, "mAh", _OURS),
    "BATT_LOW_MAH": ParamSpec("battery_low_mah", 1.0, 0, 1_000_000, "mAh", _OURS),
    "DISARM_DELAY": ParamSpec("disarm_delay_s", 1.0, 0, 127, "s"),
    "NTF_LED_OVERRIDE": ParamSpec("led_override", 1.0, 0, 1),
    # ArduPilot's is a bitmask; here one switch (0 skips every pre-arm check)
    "ARMING_CHECK": ParamSpec("arming_check", 1.0, 0, 1, "", _OURS),
    "SIM_WIND_SPD": ParamSpec("wind_speed_m_s", 1.0, 0, 40, "m/s", _OURS),
    "SIM_WIND_DIR": ParamSpec("wind_dir_deg", 1.0, -360, 360, "deg", _OURS),
    "SIM_WIND_TURB": ParamSpec("turbulence_severity", 1.0, 0, 7, "", _OURS),
    "SIM_GPS_NOISE": ParamSpec("gps_noise_m", 1.0, 0, 20, "m", _OURS),
    "SR0_POSITION": ParamSpec("telemetry_hz", 1.0, 0, 50, "Hz"),
    "SR0_EXT_STAT": ParamSpec("ext_stat_hz", 1.0, 0, 50, "Hz"),
    "SR0_EXTRA1": ParamSpec("extra1_hz", 1.0, 0, 50, "Hz"),
    "SR0_EXTRA2": ParamSpec("extra2_hz", 1.0, 0, 50, "Hz"),
}

#: read-only parameters that are not config fields
READ_ONLY = ("SYSID_THISMAV", "FRAME_CLASS", "FRAME_TYPE")


def param_names() -> list[str]:
    """All parameter names, in the order PARAM_VALUE reports them (index = position)."""
    return [*READ_ONLY, *PARAMS]


def get_param(cfg: VehicleConfig, name: str, sysid: int) -> float | None:
    """Value of parameter ``name`` in its ArduPilot unit, or None if there is no such parameter."""
    if name == "SYSID_THISMAV":
        return float(sysid)
    if name == "FRAME_CLASS":
        return 1.0  # quad
    if name == "FRAME_TYPE":
        return 1.0  # X
    if name not in PARAMS:
        return None
    spec = PARAMS[name]
    return float(getattr(cfg, spec.field)) * spec.scale


def refusal(name: str, value: float) -> str:
    """Why ``name`` = ``value`` (ArduPilot unit) would be refused, briefly ('read-only', 'not finite',
    'range 10..2000 cm/s'); '' when it is accepted. Raises KeyError for a name that is not a parameter."""
    if name in READ_ONLY:
        return "read-only"
    spec = PARAMS[name]
    if not math.isfinite(value):
        return "not finite"
    if not spec.lo <= value <= spec.hi:
        unit = f" {spec.unit}" if spec.unit else ""
        return f"range {spec.lo:g}..{spec.hi:g}{unit}"
    return ""


def set_param(cfg: VehicleConfig, name: str, value: float) -> VehicleConfig | None:
    """A new config with ``name`` set to ``value`` (ArduPilot unit).

    None for a name that is not a parameter (no answer, as ArduPilot); :class:`ParamRefused` for a
    read-only one or a value that is not finite or outside the parameter's range.
    """
    if name not in PARAMS and name not in READ_ONLY:
        return None
    why = refusal(name, value)
    if why:
        raise ParamRefused(name, value, why)
    spec = PARAMS[name]
    current = getattr(cfg, spec.field)
    if isinstance(current, bool):
        new: object = bool(round(value))
    elif isinstance(current, int):
        new = int(round(value / spec.scale))
    else:
        new = float(value) / spec.scale
    return dataclasses.replace(cfg, **{spec.field: new})


def config_refusals(cfg: VehicleConfig) -> list[str]:
    """Every parameter of ``cfg`` that a PARAM_SET would refuse, as 'NAME: why' (empty when all fit)."""
    out = []
    for name in PARAMS:
        value = get_param(cfg, name, 0)
        why = refusal(name, value) if value is not None else ""
        if why:
            out.append(f"{name} = {value:g}: {why}")
    return out
