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

#: Skybrush's drone-show parameters (its fork's AC_DroneShowManager var_info, CMCopter-4.5): name -> spec on
#: ``VehicleConfig.show``; ranges are the fork's @Range, or its @Values where it gives no range
_SB = "Skybrush fork"
PARAMS.update({
    "SHOW_START_TIME": ParamSpec("show.start_time_gps_s", 1.0, -1, 604799, "s", _SB),
    "SHOW_ORIGIN_LAT": ParamSpec("show.origin_lat_e7", 1.0, -900000000, 900000000, "1e-7 deg", _SB),
    "SHOW_ORIGIN_LNG": ParamSpec("show.origin_lng_e7", 1.0, -1800000000, 1800000000, "1e-7 deg", _SB),
    "SHOW_ORIENTATION": ParamSpec("show.orientation_deg", 1.0, -1, 360, "deg", _SB),
    "SHOW_START_AUTH": ParamSpec("show.start_auth", 1.0, 0, 3, "", _SB),
    "SHOW_LED0_TYPE": ParamSpec("show.led0_type", 1.0, 0, 14, "", _SB),
    "SHOW_LED0_COUNT": ParamSpec("show.led0_count", 1.0, -128, 127, "", _SB),
    "SHOW_LED0_CHAN": ParamSpec("show.led0_chan", 1.0, -128, 127, "", _SB),
    "SHOW_MODE_BOOT": ParamSpec("show.mode_boot", 1.0, 0, 3, "", _SB),
    "SHOW_PRE_LIGHTS": ParamSpec("show.pre_lights", 1.0, 0, 100, "", _SB),
    "SHOW_CTRL_MODE": ParamSpec("show.ctrl_mode", 1.0, 0, 3, "", _SB),
    "SHOW_ORIGIN_AMSL": ParamSpec("show.origin_amsl_mm", 1.0, -10000000, 10000000, "mm", _SB),
    "SHOW_GROUP": ParamSpec("show.group", 1.0, 0, 7, "", _SB),
    "SHOW_CTRL_RATE": ParamSpec("show.ctrl_rate_hz", 1.0, 1, 50, "Hz", _SB),
    "SHOW_TAKEOFF_ERR": ParamSpec("show.takeoff_err_m", 1.0, 0, 20, "m", _SB),
    "SHOW_VEL_FF_GAIN": ParamSpec("show.vel_ff_gain", 1.0, 0, 1, "", _SB),
    "SHOW_TAKEOFF_ALT": ParamSpec("show.takeoff_alt_m", 1.0, 0, 5, "m", _SB),
    "SHOW_SYNC_MODE": ParamSpec("show.sync_mode", 1.0, 0, 1, "", _SB),
    "SHOW_LED0_GAMMA": ParamSpec("show.led0_gamma", 1.0, 1, 5, "", _SB),
    "SHOW_HFENCE_EN": ParamSpec("show.hfence_en", 1.0, 0, 1, "", _SB),
    "SHOW_HFENCE_DIST": ParamSpec("show.hfence_dist_m", 1.0, 1, 1000, "m", _SB),
    "SHOW_HFENCE_TO": ParamSpec("show.hfence_to_s", 1.0, 0, 120, "s", _SB),
    "SHOW_LED0_WTEMP": ParamSpec("show.led0_wtemp", 1.0, 0, 15000, "K", _SB),
    "SHOW_MAX_XY_ERR": ParamSpec("show.max_xy_err_m", 1.0, 0, 20, "m", _SB),
    "SHOW_MAX_Z_ERR": ParamSpec("show.max_z_err_m", 1.0, 0, 20, "m", _SB),
    "SHOW_POST_ACTION": ParamSpec("show.post_action", 1.0, 0, 3, "", _SB),
    "SHOW_BFENCE_EN": ParamSpec("show.bfence_en", 1.0, 0, 1, "", _SB),
    "SHOW_BFENCE_DXY": ParamSpec("show.bfence_dxy_m", 1.0, 0, 1000, "m", _SB),
    "SHOW_BFENCE_DZ": ParamSpec("show.bfence_dz_m", 1.0, 0, 1000, "m", _SB),
    "SHOW_BFENCE_TO": ParamSpec("show.bfence_to_s", 1.0, 0, 120, "s", _SB),
    "SHOW_BFENCE_ACT": ParamSpec("show.bfence_act", 1.0, 0, 5, "", _SB),
    "SHOW_LED0_MINBRI": ParamSpec("show.led0_minbri", 1.0, 0, 1, "", _SB),
})


def _get_field(cfg: object, path: str) -> object:
    """``cfg.a.b`` for path 'a.b' (nested frozen dataclasses)."""
    for part in path.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _replace_field(cfg: VehicleConfig, path: str, value: object) -> VehicleConfig:
    """A copy of ``cfg`` with the (possibly nested, 'show.start_auth') field replaced."""
    head, _, rest = path.partition(".")
    if not rest:
        return dataclasses.replace(cfg, **{head: value})  # type: ignore[arg-type]
    return dataclasses.replace(cfg, **{head: _replace_field(getattr(cfg, head), rest, value)})  # type: ignore[arg-type]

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
    return float(_get_field(cfg, spec.field)) * spec.scale  # type: ignore[arg-type]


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
        why = f"range {spec.lo:g}..{spec.hi:g}{unit}"
        if len(f"Param denied {name}: {why}") > 50:  # it goes out as one STATUSTEXT
            why = f"range +-{spec.hi:g}" if spec.lo == -spec.hi else f"range {spec.lo:g}..{spec.hi:g}"
        return why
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
    current = _get_field(cfg, spec.field)
    if isinstance(current, bool):
        new: object = bool(round(value))
    elif isinstance(current, int):
        new = int(round(value / spec.scale))
    else:
        new = float(value) / spec.scale
    return _replace_field(cfg, spec.field, new)


def config_refusals(cfg: VehicleConfig) -> list[str]:
    """Every parameter of ``cfg`` that a PARAM_SET would refuse, as 'NAME: why' (empty when all fit)."""
    out = []
    for name in PARAMS:
        value = get_param(cfg, name, 0)
        why = refusal(name, value) if value is not None else ""
        if why:
            out.append(f"{name} = {value:g}: {why}")
    return out
