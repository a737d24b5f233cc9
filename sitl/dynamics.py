"""JSBSim flight dynamics of one quad: the project's own ``quad15`` aircraft, driven by four rotor thrusts.

Units at this boundary are SI; JSBSim's feet and pounds stay inside this module. Frames: local
north-east-down (NED) relative to the vehicle's local origin, body front-right-down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sitl.config import AirframeConfig
from sitl.errors import ModelLoadError
from sitl.geo import latlon_to_ne, ne_to_latlon

if TYPE_CHECKING:
    import jsbsim

FT_M = 0.3048
AIRCRAFT_DIR = Path(__file__).resolve().parent / "aircraft"
MODEL_NAME = "quad15"

_logger_installed = False


def install_quiet_logger() -> None:
    """Silence JSBSim's banners and messages (set_debug_level(0) alone does not)."""
    global _logger_installed
    if _logger_installed:
        return
    import jsbsim

    class _Quiet(jsbsim.FGLogger):
        def set_level(self, level: object) -> None:
            pass

        def message(self, message: str) -> None:
            pass

        def file_location(self, filename: str, line: int) -> None:
            pass

        def format(self, format: object) -> None:  # noqa: A002 - JSBSim's name
            pass

        def flush(self) -> None:
            pass

    jsbsim.set_logger(_Quiet())
    _logger_installed = True


def _node(pm: jsbsim.FGPropertyManager, name: str) -> jsbsim.FGPropertyNode:
    """A JSBSim property node that the aircraft file must define (ModelLoadError when it does not)."""
    node = pm.get_node(name)
    if node is None:
        raise ModelLoadError(f"the JSBSim aircraft has no property {name!r}")
    return node


@dataclass
class RigidState:
    """True state of the airframe; angles in radians.

    pos_ned_m is relative to the local origin, whose height is the centre of gravity's when the quad
    stands on flat ground there (so z is 0 on the ground, as an autopilot's EKF reports it).
    """

    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_frd_rad_s: tuple[float, float, float]
    agl_m: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


class QuadDynamics:
    """One JSBSim instance of the quad, standing on the ground at (lat0, lon0) + (north, east)."""

    def __init__(
        self,
        origin_lat_deg: float,
        origin_lon_deg: float,
        ground_amsl_m: float,
        home_ne_m: tuple[float, float],
        dt_s: float,
        airframe: AirframeConfig,
        substeps: int = 1,
    ) -> None:
        import jsbsim

        install_quiet_logger()
        self.airframe = airframe
        self.dt_s = dt_s
        #: JSBSim steps per ``step`` call (each dt_s / substeps long)
        self.substeps = max(1, int(substeps))
        self.lat0_deg, self.lon0_deg = origin_lat_deg, origin_lon_deg
        self.ground_amsl_m = ground_amsl_m
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        if not fdm.load_model_with_paths(
            MODEL_NAME, str(AIRCRAFT_DIR), fdm.get_engine_path(), fdm.get_systems_path()
        ):
            raise ModelLoadError(f"JSBSim could not load {AIRCRAFT_DIR / MODEL_NAME}")
        fdm.disable_output()
        fdm.set_dt(dt_s / self.substeps)
        lat, lon = ne_to_latlon(origin_lat_deg, origin_lon_deg, home_ne_m[0], home_ne_m[1])
        fdm["ic/lat-geod-deg"] = lat
        fdm["ic/long-gc-deg"] = lon
        fdm["ic/terrain-elevation-ft"] = ground_amsl_m / FT_M
        fdm["ic/h-agl-ft"] = (airframe.cg_height_m - 0.002) / FT_M
        for name in ("ic/psi-true-deg", "ic/u-fps", "ic/v-fps", "ic/w-fps", "ic/p-rad_sec", "ic/q-rad_sec", "ic/r-rad_sec"):
            fdm[name] = 0.0
        fdm.run_ic()
        self.fdm = fdm
        pm = fdm.get_property_manager()
        self._thrust_nodes = [_node(pm, f"fcs/rotor-thrust-n[{i}]") for i in range(4)]
        self._yaw_node = _node(pm, "fcs/yaw-moment-nm")
        self._wind_nodes = [_node(pm, f"atmosphere/wind-{a}-fps") for a in ("north", "east", "down")]
        names = (
            "position/lat-geod-deg", "position/long-gc-deg", "position/h-sl-ft", "position/h-agl-ft",
            "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
            "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
            "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
        )
        self._state_nodes = [_node(pm, n) for n in names]
        self.gravity_m_s2 = fdm["accelerations/gravity-ft_sec2"] * FT_M
        #: actual rotor thrusts after the motor lag, newtons
        self.rotor_thrust_n = [0.0, 0.0, 0.0, 0.0]
        #: 1.0 healthy, 0.0 failed (fault injection)
        self.rotor_health = [1.0, 1.0, 1.0, 1.0]
        self.wind_ned_m_s = (0.0, 0.0, 0.0)
        self.state = self.read_state()

    def set_wind(self, wind_ned_m_s: tuple[float, float, float]) -> None:
        """Set the air's velocity (where it blows TO), NED, m/s."""
        self.wind_ned_m_s = wind_ned_m_s
        for node, w in zip(self._wind_nodes, wind_ned_m_s, strict=False):
            node.set_double_value(w / FT_M)

    def set_turbulence(self, severity: int, wind_at_6m_m_s: float) -> None:
        """Dryden (MIL-F-8785C) turbulence of ``severity`` 1..7 for a wind of ``wind_at_6m_m_s``; 0 = off."""
        fdm = self.fdm
        fdm["atmosphere/turb-type"] = 3 if severity > 0 else 0
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = max(wind_at_6m_m_s, 0.0) / FT_M
        fdm["atmosphere/turbulence/milspec/severity"] = min(max(int(severity), 0), 7)

    def step(self, rotor_cmd_n: list[float]) -> RigidState:
        """Advance one dt with commanded rotor thrusts (N, ArduPilot quad-X order); returns the new state."""
        af = self.airframe
        alpha = min(1.0, self.dt_s / self.substeps / af.motor_tau_s)
        thrust = self.rotor_thrust_n
        cmds = [min(max(rotor_cmd_n[i], 0.0), af.rotor_max_thrust_n) * self.rotor_health[i] for i in range(4)]
        for _ in range(self.substeps):
            for i in range(4):
                thrust[i] += (cmds[i] - thrust[i]) * alpha
                if thrust[i] < 1e-6:
                    thrust[i] = 0.0  # no denormals: they make the float arithmetic crawl
                self._thrust_nodes[i].set_double_value(thrust[i])
            # rotors 0 and 1 spin one way, 2 and 3 the other: their drag torque yaws the frame
            self._yaw_node.set_double_value(
                af.yaw_torque_per_thrust_m * (thrust[0] + thrust[1] - thrust[2] - thrust[3]))
            self.fdm.run()
        self.state = self.read_state()
        return self.state

    def read_state(self) -> RigidState:
        """Read the true state from JSBSim (SI units, local NED)."""
        v = [n.get_double_value() for n in self._state_nodes]
        north, east = latlon_to_ne(self.lat0_deg, self.lon0_deg, v[0], v[1])
        alt_amsl_m = v[2] * FT_M
        return RigidState(
            pos_ned_m=(north, east, -(alt_amsl_m - self.ground_amsl_m - self.airframe.cg_height_m)),
            vel_ned_m_s=(v[4] * FT_M, v[5] * FT_M, v[6] * FT_M),
            roll_rad=v[7],
            pitch_rad=v[8],
            yaw_rad=math.atan2(math.sin(v[9]), math.cos(v[9])),
            rates_frd_rad_s=(v[10], v[11], v[12]),
            agl_m=v[3] * FT_M,
            lat_deg=v[0],
            lon_deg=v[1],
            alt_amsl_m=alt_amsl_m,
        )
