"""Onboard mode without sockets: Skybrush's wire formats (gcs/showproto.py) against the firmware's and
skybrush-server's layouts, and the onboard role machine (gcs/onboard.py OnboardRoles): states in,
commands out."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from gcs import showproto as sp
from gcs.autopilot import show_needs
from gcs.flightdata import FlightConfig, OnboardConfig, Role
from gcs.frames import FrameMap, latlon_to_ne_m, ne_to_show_xy
from gcs.links import COPTER_MODES, LandedState, VehicleState
from gcs.onboard import OnboardRoles, show_origin_lat_lon, vehicle_unix_s
from gcs.plan import timeline
from tests.gcs.showkit import line_show
from tests.gcs.test_gcs_roles import WALL_S, Sent


# ---------------------------------------------------------------------------------------------- wire
def firmware_status(start_tow: int, rgb565: int, flags: int, stage: int, fix: int, sats: int, auth: int,
                    far: bool, elapsed_s: int) -> bytes:
    """The 16 bytes AC_DroneShowManager::send_drone_show_status writes (memcpy layout of the C code)."""
    packet = bytearray(16)
    packet[0:4] = struct.pack("<i", start_tow)
    packet[4:6] = struct.pack("<H", rgb565)
    packet[6] = flags
    packet[7] = stage & 0x0F
    packet[8] = min(fix, 7) | (min(sats, 31) << 3)
    packet[9] = (1 & 0x03) | ((auth & 0x03) << 2) | (0x80 if far else 0)
    packet[10:12] = struct.pack("<h", elapsed_s)
    packet[12], packet[13] = 0, 0
    return bytes(packet)


def test_status_decodes_the_firmware_layout() -> None:
    raw = firmware_status(86418, sp.rgb_to_rgb565((255, 0, 128)), 0x80 | 0x40 | 0x20 | 0x10 | 0x04,
                          int(sp.Stage.PERFORMING), 3, 12, int(sp.Authorization.LIVE), True, -7)
    s = sp.decode_status(raw)
    assert s.start_tow_s == 86418 and s.stage == sp.Stage.PERFORMING and s.auth == sp.Authorization.LIVE
    assert s.has_show and s.has_start_time and s.has_origin and s.has_orientation and s.authorised
    assert not s.gps_time_bad and not s.fence_breached and s.far_from_expected
    assert (s.gps_fix, s.satellites, s.elapsed_s) == (3, 12, -7)
    assert s.rgb == (255, 0, 132)  # 128 -> 5 bits 16 -> 132: RGB565 keeps the top bits


def test_status_unset_start_and_truncated_packet() -> None:
    raw = firmware_status(-1, 0, 0, int(sp.Stage.WAIT_FOR_START_TIME), 0, 0, 0, False, 0)
    s = sp.decode_status(raw.rstrip(b"\x00"))  # MAVLink 2 truncates trailing zeros
    assert s.start_tow_s is None and s.stage == sp.Stage.WAIT_FOR_START_TIME and not s.has_start_time
    assert sp.decode_status(b"").stage == sp.Stage.OFF
    assert sp.decode_status(firmware_status(5, 0, 0, 15, 0, 0, 0, False, 0)).stage == sp.Stage.UNKNOWN


@pytest.mark.parametrize("rgb", [(0, 0, 0), (255, 255, 255), (255, 0, 0), (0, 255, 0), (0, 0, 255), (8, 4, 8)])
def test_rgb565_round_trip_of_colours_it_holds(rgb: tuple[int, int, int]) -> None:
    assert sp.rgb565_to_rgb(sp.rgb_to_rgb565(rgb)) == rgb


def test_gps_time_of_week() -> None:
    # 2024-01-01 00:00:00 UTC was a Monday of GPS week 2295: one day and the 18 leap seconds into it
    assert sp.unix_to_gps_week_s(1704067200.0) == (2295, 86418.0)
    assert sp.gps_week_s_to_unix(2295, 86418.0) == 1704067200.0
    week, tow = sp.unix_to_gps_week_s(1704067200.25)
    assert week == 2295 and tow == pytest.approx(86418.25)


def test_start_config_as_the_firmware_reads_it() -> None:
    now = 1704067200.0
    data = sp.start_config(now + 12.5, sp.Authorization.LIVE, now)
    assert len(data) == 12 and data[0] == sp.START_CONFIG
    # the firmware's start_config_t: int32 start (GPS s of week), int8 authorisation, int32 countdown (ms)
    start, auth, countdown = struct.unpack_from("<iBi", data, 1)
    assert (start, auth, countdown) == (86418 + 12, 1, 12500)
    # skybrush-server's extra millisecond part
    assert struct.unpack_from("<H", data, 10) == (500,)
    clear = sp.start_config(None, sp.Authorization.REVOKED, now)
    assert struct.unpack_from("<iBi", clear, 1) == (-0x80000000, 0, -0x80000000)
    keep = sp.start_config(None, sp.Authorization.REHEARSAL, now, keep_start=True)
    assert struct.unpack_from("<iBi", keep, 1) == (0x7FFFFFFF, 2, 0x7FFFFFFF)


def test_start_config_wraps_at_the_week_end() -> None:
    end_of_week = sp.gps_week_s_to_unix(2295, sp.SECONDS_PER_WEEK - 1.0)
    data = sp.start_config(end_of_week + 3.0, sp.Authorization.LIVE, end_of_week)
    assert struct.unpack_from("<i", data, 1) == (2,)


def test_origin_command_as_user_2_carries_it() -> None:
    params, (x, y, z) = sp.origin_command(-35.3632621, 149.1652374, -90.0)
    assert params == (0.0, 0.0, 0.0, 270.0)
    assert (x, y, z) == (-353632621, 1491652374, float(sp.AMSL_UNSET_MM))
    assert sp.origin_command(1.0, 2.0, 0.0, amsl_m=584.25)[1][2] == 584250.0
    assert sp.origin_params(1.0, 2.0, 400.0) == [("SHOW_ORIGIN_LAT", 1e7), ("SHOW_ORIGIN_LNG", 2e7),
                                                  ("SHOW_ORIENTATION", 40.0)]


def test_show_origin_from_the_preflight_frame() -> None:
    """The frame puts vehicle 1's EKF origin at home_enu_m[0]; the origin found maps back to (0, 0)."""
    class _Link:
        def __init__(self, st: VehicleState) -> None:
            self.state = st

    class _Fleet:
        links = [_Link(VehicleState(1, origin_lat_lon_deg=(-35.36, 149.16)))]

    heading = 30.0
    frame = FrameMap(np.array([[12.0, -7.0, 0.0]]), heading)
    lat, lon = show_origin_lat_lon(_Fleet(), frame)  # type: ignore[arg-type]
    ne = latlon_to_ne_m(lat, lon, np.array([-35.36]), np.array([149.16]))
    assert ne_to_show_xy(ne, heading)[0] == pytest.approx([12.0, -7.0], abs=1e-3)


def test_vehicle_time_follows_its_boot_clock() -> None:
    st = VehicleState(1, system_time_unix_s=1000.0, system_time_boot_s=50.0, boot_time_s=53.0, pos_wall_s=7.0,
                      heard_wall_s=7.0)
    assert vehicle_unix_s(st, 4.0, 7.0) == pytest.approx(1003.0)
    assert vehicle_unix_s(st, 4.0, 7.01) == pytest.approx(1003.04)  # extrapolated
    assert vehicle_unix_s(st, 4.0, 9.0, extrapolate_s=0.5) == pytest.approx(1003.5)  # at most one period
    assert vehicle_unix_s(VehicleState(2), 1.0, 0.0) is None


def test_onboard_needs_the_gcs_failsafe_off_and_no_led_override() -> None:
    needs = {n.name: n for n in show_needs(line_show(2), onboard=True)}
    assert needs["FS_GCS_ENABLE"].value == 0 and "NTF_LED_OVERRIDE" not in needs
    assert {n.name: n.value for n in show_needs(line_show(2))}["FS_GCS_ENABLE"] == 5


# ---------------------------------------------------------------------------------------------- roles
class Rig:
    """OnboardRoles for ``n`` line-show drones on the ground, in DRONE_SHOW, with settable show statuses."""

    def __init__(self, n: int = 2, **onboard: float) -> None:
        self.cfg = FlightConfig(mode="onboard", onboard=OnboardConfig(**onboard))  # type: ignore[arg-type]
        self.tl = timeline(line_show(n), self.cfg.takeoff_alt_m, self.cfg.landing_alt_m)
        self.states = [VehicleState(i + 1) for i in range(n)]
        self.stage = [sp.Stage.WAIT_FOR_START_TIME] * n
        self.held: list[int] = []
        self.sent, self.events = Sent(), []
        self.roles = OnboardRoles(self.cfg, self.cfg.onboard, self.tl, self.states, self.sent,
                                  lambda sysid, kind, text: self.events.append((sysid, kind, text)),
                                  status=self.status, hold=self.held.append, monotonic=lambda: WALL_S)
        self.pos = np.zeros((n, 3))
        for st in self.states:
            self.put(st, 0.0, armed=False, landed=LandedState.ON_GROUND)

    def status(self, i: int) -> sp.ShowStatus:
        return sp.decode_status(firmware_status(100, 0, 0xF4, int(self.stage[i]), 3, 12, 1, False, 0))

    def put(self, st: VehicleState, alt_m: float, armed: bool, landed: LandedState,
            mode: int = sp.DRONE_SHOW_MODE) -> None:
        st.pos_ned_m, st.armed, st.landed_state, st.custom_mode = (0.0, 0.0, -alt_m), armed, landed, mode
        st.heartbeat_wall_s = st.pos_wall_s = WALL_S
        self.pos[st.sysid - 1] = [4.0 * (st.sysid - 1), 0.0, alt_m]

    def step(self, t: float) -> None:
        self.roles.step(t, self.pos, self.pos)

    def kinds(self) -> list[str]:
        return [kind for _, kind, _ in self.events]


def test_the_vehicle_takes_off_by_itself_and_no_takeoff_is_sent() -> None:
    rig = Rig(2)
    lift = float(rig.tl.liftoff_s[0])
    rig.step(lift + 1.0)
    assert list(rig.roles.role) == [Role.GROUND, Role.GROUND] and rig.sent.take() == []
    rig.stage[0] = sp.Stage.TAKEOFF
    rig.put(rig.states[0], 0.2, armed=True, landed=LandedState.TAKEOFF)
    rig.step(lift + 1.5)
    assert rig.roles.role[0] == Role.TAKEOFF and rig.sent.take() == []
    rig.put(rig.states[0], 3.0, armed=True, landed=LandedState.IN_AIR)
    rig.stage[0] = sp.Stage.PERFORMING
    rig.step(lift + 3.0)
    assert rig.roles.role[0] == Role.SHOW


def test_a_vehicle_that_misses_its_start_is_held_on_the_ground() -> None:
    rig = Rig(2, late_start_s=7.0)
    lift = float(rig.tl.liftoff_s[1])
    rig.step(lift + 6.9)
    assert rig.roles.role[1] == Role.GROUND and not rig.held
    rig.stage[1] = sp.Stage.LANDED  # the firmware gave up 5 s late
    rig.step(lift + 7.1)
    assert rig.roles.role[1] == Role.OUT and rig.roles.missed[1] and 1 in rig.held
    assert (2, "disarm") in rig.sent.take()
    text = [t for s, k, t in rig.events if k == "missed_start" and s == 2][0]
    assert "still on the ground 7.1 s after its takeoff time (show stage LANDED, disarmed): held on the ground" in text


def flying(rig: Rig, i: int, t: float) -> None:
    rig.stage[i] = sp.Stage.PERFORMING
    rig.put(rig.states[i], 5.0, armed=True, landed=LandedState.IN_AIR)
    rig.step(t)
    rig.step(t)
    assert rig.roles.role[i] == Role.SHOW


def test_end_of_show_sends_nothing_the_firmware_lands_itself() -> None:
    rig = Rig(1)
    flying(rig, 0, float(rig.tl.liftoff_s[0]) + 2.0)
    rig.sent.take()
    rig.step(float(rig.tl.land_s[0]) + 0.01)
    assert rig.roles.role[0] == Role.LAND and rig.roles.completed[0] and rig.sent.take() == []
    rig.stage[0] = sp.Stage.LANDED
    rig.put(rig.states[0], 0.0, armed=False, landed=LandedState.ON_GROUND)
    rig.step(float(rig.tl.land_s[0]) + 5.0)
    assert rig.roles.role[0] == Role.DONE


@pytest.mark.parametrize("how, expect", [
    ("mode", "vehicle switched to LAND"), ("stage", "its show stage is RTL"), ("guided", "vehicle switched to GUIDED")])
def test_the_vehicles_own_failsafe_is_seen(how: str, expect: str) -> None:
    rig = Rig(1)
    t = float(rig.tl.liftoff_s[0]) + 2.0
    flying(rig, 0, t)
    if how == "mode":
        rig.put(rig.states[0], 5.0, armed=True, landed=LandedState.IN_AIR, mode=COPTER_MODES["LAND"])
    elif how == "guided":
        rig.put(rig.states[0], 5.0, armed=True, landed=LandedState.IN_AIR, mode=COPTER_MODES["GUIDED"])
    else:
        rig.stage[0] = sp.Stage.RTL
    rig.step(t + 0.1)
    assert rig.roles.role[0] == Role.FAILSAFE
    assert [t for _, k, t in rig.events if k == "vehicle_failsafe"] == [expect]


def test_a_lost_vehicle_flies_on_unheard_and_is_counted() -> None:
    rig = Rig(2)
    t = float(rig.tl.liftoff_s[0]) + 2.0
    flying(rig, 0, t)
    rig.roles.links(np.array([False, True]))
    assert rig.roles.lost[0] and rig.roles.unheard[0] and not rig.roles.unheard[1]
    assert "flies its show onboard" in [t for _, k, t in rig.events if k == "link_lost"][0]
    assert rig.sent.take() == []  # nothing is sent to it: it cannot hear


def test_abort_flies_the_airborne_in_guided_and_holds_the_rest() -> None:
    rig = Rig(2)
    t = float(rig.tl.liftoff_s[0]) + 2.0
    flying(rig, 0, t)
    rig.sent.take()
    rig.roles.request_abort("operator abort (test)")
    rig.roles.abort(rig.pos)
    assert list(rig.roles.role) == [Role.ABORT, Role.OUT]
    sent = rig.sent.take()
    assert (1, "set mode GUIDED") in sent and (2, "disarm") in sent and rig.held == [1]
    # in GUIDED now: not a failsafe of its own
    rig.put(rig.states[0], 5.0, armed=True, landed=LandedState.IN_AIR, mode=COPTER_MODES["GUIDED"])
    rig.step(t + 0.5)
    assert rig.roles.role[0] == Role.ABORT


# ---------------------------------------------------------------------------------------------- CLI
def test_fly_help_shows_the_mode_and_every_onboard_default(capsys) -> None:
    from clipswarm.cli import main

    assert main(["fly", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "--mode {stream,onboard}" in out and "(default: stream)" in out
    for flag, default in (("--onboard-countdown-s", 20.0), ("--onboard-status-hz", 2.0), ("--onboard-late-start-s", 7.0),
                          ("--ftp-reply-timeout-s", 0.3)):
        assert flag in out
        after = out.split(flag + " ", 2)[-1]
        assert f"(default: {default})" in after.split("--", 1)[0], flag


def test_fly_refuses_an_unknown_mode(tmp_path, capsys) -> None:
    from clipswarm.cli import main
    from shows.io import write_show

    show = tmp_path / "s.json"
    write_show(line_show(2), show)
    assert main(["fly", str(show), "--fleet", "udpout:127.0.0.1:14550+2", "--mode", "both"]) == 2
    assert "invalid choice: 'both'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- start
class _FakeLink:
    def __init__(self, sysid: int) -> None:
        self.sysid, self.state, self.sent = sysid, VehicleState(sysid), []

    def data16(self, kind: int, payload: bytes) -> None:
        self.sent.append((kind, bytes(payload)))


class _FakeFleet(Sent):
    def __init__(self, n: int) -> None:
        super().__init__()
        self.links = [_FakeLink(i + 1) for i in range(n)]


def test_the_start_is_resent_until_confirmed_and_an_unconfirmed_vehicle_is_held() -> None:
    from gcs.onboard import OnboardFlight

    show = line_show(2)
    fleet = _FakeFleet(2)
    cfg = FlightConfig(mode="onboard", onboard=OnboardConfig(resend_s=1.0, confirm_by_s=9.0))
    f = OnboardFlight(fleet, show, FrameMap(np.zeros((2, 3))), cfg, payloads=[b"", b""])  # type: ignore[arg-type]
    f.start_unix_s = 1704067200.0 + 20.0  # GPS TOW 86438
    lift = float(f.tl.liftoff_s[1])
    f.t = -20.0
    f._confirm_start()
    assert [len(link.sent) for link in fleet.links] == [1, 1]
    start = struct.unpack_from("<iB", fleet.links[0].sent[0][1], 1)
    assert fleet.links[0].sent[0][0] == sp.CUSTOM_PACKET_TYPE and start == (86438, 1)
    # vehicle 1 confirms; vehicle 2 does not answer: only vehicle 2 is sent it again, once a second
    fleet.links[0].state.show_status = firmware_status(86438, 0, 0xF4, 2, 3, 12, 1, False, -19)
    fleet.links[0].state.show_status_wall_s = 1.0
    f.t = -19.5
    f._confirm_start()
    assert [len(link.sent) for link in fleet.links] == [1, 1]
    f.t = -18.9
    f._confirm_start()
    assert [len(link.sent) for link in fleet.links] == [1, 2] and f.confirmed.tolist() == [True, False]
    # 9 s before its takeoff: held on the ground, its authorisation revoked
    f.t = lift - 9.0 + 0.01
    f._confirm_start()
    assert f.role[1] == Role.OUT and f.roles.missed.tolist() == [False, True]  # type: ignore[attr-defined]
    assert struct.unpack_from("<iB", fleet.links[1].sent[-1][1], 1) == (-0x80000000, 0)
    assert (2, "disarm") in fleet.take()
    text = [e.text for e in f.record.events if e.kind == "missed_start"][0]
    assert text.startswith("start time (TOW 86438 s) and authorisation not confirmed 9 s before its takeoff "
                           "(no show status heard): held on the ground")
    assert f.report_extra()["missed_start"] == [2]
