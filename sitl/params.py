"""The vehicle's MAVLink parameters: ArduPilot names and units mapped onto ``VehicleConfig`` fields."""

from __future__ import annotations

import dataclasses
import math

from sitl.config import VehicleConfig

#: name -> (VehicleConfig field, scale from the field's SI unit to the parameter's unit)
PARAMS: dict[str, tuple[str, float]] = {
    "WPNAV_SPEED": ("max_speed_xy_m_s", 100.0),  # cm/s
    "WPNAV_SPEED_UP": ("max_speed_up_m_s", 100.0),
    "WPNAV_SPEED_DN": ("max_speed_down_m_s", 100.0),
    "WPNAV_ACCEL": ("max_accel_xy_m_s2", 100.0),  # cm/s/s
    "WPNAV_ACCEL_Z": ("max_accel_z_m_s2", 100.0),
    "PILOT_SPEED_UP": ("takeoff_speed_m_s", 100.0),
    "LAND_SPEED": ("land_speed_m_s", 100.0),
    "LAND_ALT_LOW": ("land_slow_alt_m", 100.0),  # cm
    "RTL_ALT": ("rtl_alt_m", 100.0),
    "GUID_TIMEOUT": ("guided_hold_timeout_s", 1.0),
    "FS_GUID_LAND": ("guided_land_timeout_s", 1.0),  # not ArduPilot's: hold -> land after this long
    "FENCE_ENABLE": ("fence_enable", 1.0),
    "FENCE_RADIUS": ("fence_radius_m", 1.0),
    "FENCE_ALT_MAX": ("fence_alt_max_m", 1.0),
    "BATT_CAPACITY": ("battery_capacity_mah", 1.0),
    "BATT_LOW_MAH": ("battery_low_mah", 1.0),
    "DISARM_DELAY": ("disarm_delay_s", 1.0),
    "NTF_LED_OVERRIDE": ("led_override", 1.0),
    "ARMING_CHECK": ("arming_check", 1.0),
    "SIM_WIND_SPD": ("wind_speed_m_s", 1.0),
    "SIM_WIND_DIR": ("wind_dir_deg", 1.0),
    "SIM_WIND_TURB": ("turbulence_severity", 1.0),
    "SIM_GPS_NOISE": ("gps_noise_m", 1.0),
    "SR0_POSITION": ("telemetry_hz", 1.0),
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
    field, scale = PARAMS[name]
    return float(getattr(cfg, field)) * scale


def set_param(cfg: VehicleConfig, name: str, value: float) -> VehicleConfig | None:
    """A new config with ``name`` set to ``value`` (ArduPilot unit); None if unknown or read-only."""
    if name not in PARAMS or not math.isfinite(value):
        return None
    field, scale = PARAMS[name]
    current = getattr(cfg, field)
    if isinstance(current, bool):
        new: object = bool(round(value))
    elif isinstance(current, int):
        new = int(round(value / scale))
    else:
        new = float(value) / scale
    return dataclasses.replace(cfg, **{field: new})
