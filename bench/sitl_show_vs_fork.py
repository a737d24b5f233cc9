"""Our SITL's drone-show mode (mode 127) against Skybrush's firmware built as ArduPilot SITL, driven by the
same raw MAVLink: one vehicle each, the gentle show of tests/sitl/skybfactory.py (up 5 m, 6 m forward, 4 m
left, down; lights change at 3, 8, 14, 18 and 22 s), in real time. (Not a test: it needs the fork's
``arducopter`` binary, built as ``../shared/reference/ardupilot-sitl.md`` says.)

Per vehicle: the show file is put where each firmware keeps it (the fork's SITL reads ``./collmot/show.skyb``
in its working folder; ours, ``vehicle.files``), then MAV_CMD_USER_1 reload, MAV_CMD_USER_2 origin (the
vehicle's home, orientation 0, no AMSL), the GCS's show parameters, and a DATA16 start packet (GPS time of
week from the vehicle's SYSTEM_TIME + 15 s, live authorisation), as skybrush-server sends them. Recorded:
the mode switch, arming, liftoff (relative altitude > 0.3 m), the status packets' stages and colours, the
position (GLOBAL_POSITION_INT) against the show, landing and disarm.

    python bench/sitl_show_vs_fork.py --arducopter /work/sbfw/build/sitl/bin/arducopter [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from sitl.geo import latlon_to_ne  # noqa: E402
from sitl.skyb import parse_skyb  # noqa: E402
from tests.sitl.skybfactory import gentle_show  # noqa: E402

PARAMS = {"WPNAV_SPEED_DN": 250, "WPNAV_ACCEL": 300, "WPNAV_ACCEL_Z": 200, "PSC_JERK_XY": 10, "PSC_JERK_Z": 20}
HOME = (-35.363262, 149.165237, 584.0, 0.0)
STAGES = ["off", "init", "wait", "takeoff", "performing", "rtl", "loiter", "landing", "landed", "error", "lights"]


def rgb565(v: int) -> tuple[int, int, int]:
    """libskybrush's sb_rgb_color_decode_rgb565."""
    return ((v & 0xF800) >> 8, (v & 0x7E0) >> 3, (v & 0x1F) << 3)


class Ours:
    """One vehicle of our SITL in this process, stepped in real time in a thread, sending to ``port``."""

    def __init__(self, port: int, data: bytes) -> None:
        from sitl.config import SimConfig
        from sitl.world import VehicleSpec, World

        lat, lon, alt, _ = HOME
        from sitl.config import Origin

        self.world = World([VehicleSpec(0, 1, port, (0.0, 0.0), udp_client=True)], Origin(lat, lon, alt),
                           sim=SimConfig(gps_epoch_unix_s=time.time()))
        self.world.vehicles[1].files.write("/collmot/show.skyb", data)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self.stop.is_set():
            self.world.step()
            ahead = t0 + self.world.time_s - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(5)
        self.world.close()


class Fork:
    """The fork's SITL binary in a temporary folder holding collmot/show.skyb, sending to ``port``."""

    def __init__(self, binary: Path, port: int, data: bytes, defaults: Path | None = None) -> None:
        self.tmp = tempfile.TemporaryDirectory(prefix="sbfw-")
        wd = Path(self.tmp.name)
        (wd / "collmot").mkdir()
        (wd / "collmot" / "show.skyb").write_bytes(data)
        defaults = defaults or next((p / "Tools/autotest/default_params/copter.parm" for p in binary.resolve().parents
                                     if (p / "Tools/autotest/default_params/copter.parm").is_file()), None)
        cmd = [str(binary), "--model", "quad", "--speedup", "1", "-I", "0", "--sysid", "1", "-w",
               "--home", ",".join(str(x) for x in HOME), "--serial0", f"udpclient:127.0.0.1:{port}"]
        if defaults is not None:
            cmd += ["--defaults", str(defaults)]
        self.log = open(wd / "out.log", "wb")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(cmd, cwd=wd, stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     start_new_session=True)

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(5)
        self.log.close()
        self.tmp.cleanup()


class Probe:
    """A raw pymavlink ground station on udpin:127.0.0.1:port; keeps everything it hears."""

    def __init__(self, port: int) -> None:
        self.m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190,
                                            dialect="ardupilotmega")
        self.log: list[tuple[float, Any]] = []
        self.next_hb = 0.0

    def pump(self, seconds: float) -> None:
        end = time.time() + seconds
        while time.time() < end:
            if time.time() >= self.next_hb:
                self.next_hb = time.time() + 1.0
                self.m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self.m.recv_match(blocking=True, timeout=0.02)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.log.append((time.time(), msg))

    def last(self, kind: str) -> Any:
        return next((m for _, m in reversed(self.log) if m.get_type() == kind), None)

    def of(self, kind: str) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.log if m.get_type() == kind]

    def command(self, cmd: int, *p: float) -> None:
        q = [*p, *([0.0] * (7 - len(p)))]
        self.m.mav.command_long_send(1, 1, cmd, 0, *q)

    def ack(self, cmd: int) -> int | None:
        acks = [m.result for _, m in self.of("COMMAND_ACK") if m.command == cmd]
        return acks[-1] if acks else None


def fly(kind: str, probe: Probe, show_s: float, steps: list, traj: Any) -> dict:
    """The same sequence on either firmware; returns the figures."""
    m = probe.m
    probe.pump(1.0)
    for msg_id, hz in ((mavlink.MAVLINK_MSG_ID_DATA16, 2), (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 1),
                       (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10), (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1),
                       (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 2), (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 1)):
        probe.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
    t_boot = time.time()
    while time.time() - t_boot < 240:  # armable: pre-arm checks pass and the EKF has a position
        probe.pump(1.0)
        st = probe.last("SYS_STATUS")
        if (st is not None and st.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
                and probe.last("LOCAL_POSITION_NED") is not None and probe.last("HOME_POSITION") is not None):
            break
    ready_s = time.time() - t_boot
    for name, value in PARAMS.items():
        m.mav.param_set_send(1, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32)
    probe.pump(1.0)
    home = probe.last("HOME_POSITION")
    probe.command(mavlink.MAV_CMD_USER_1, 0)
    m.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_USER_2, 0, 0, 0, 0, 0, 0.0,
                           home.latitude, home.longitude, -32768000)
    probe.pump(1.5)
    acks = (probe.ack(mavlink.MAV_CMD_USER_1), probe.ack(mavlink.MAV_CMD_USER_2))
    # the vehicle's GPS clock minus ours, from the latest SYSTEM_TIME and when it arrived
    offsets = [m.time_unix_usec / 1e6 - t for t, m in probe.of("SYSTEM_TIME")[-5:]]
    offset = max(offsets)  # the least delayed
    gps = time.time() + offset - 315964800 + 18
    tow = int(math.ceil(gps % 604800)) + 15
    start_unix = (gps // 604800) * 604800 + tow + 315964800 - 18  # in the vehicle's clock
    body = bytes([1]) + struct.pack("<iBiH", tow, 1, 15000, 0)
    t_auth = time.time() + offset
    m.mav.data16_send(0x5C, len(body), body.ljust(16, b"\0"))
    probe.pump(15.0 + show_s + 12.0)

    def rel(t: float) -> float:
        return t + offset - start_unix

    hb = probe.of("HEARTBEAT")
    mode127 = next((rel(t) for t, h in hb if h.custom_mode == 127), None)
    armed = next((rel(t) for t, h in hb if h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED), None)
    disarmed = next((rel(t) for t, h in hb if rel(t) > 5 and not h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED), None)
    gpi = probe.of("GLOBAL_POSITION_INT")
    liftoff = next((rel(t) for t, g in gpi if armed is not None and rel(t) > armed and g.relative_alt > 300), None)
    status = [(rel(t), bytes(d.data[:d.len]).ljust(14, b"\0")) for t, d in probe.of("DATA16") if d.type == 0x5B]
    stages: dict[str, float] = {}
    wait_bytes = ""
    colours = []
    for t, raw in status:
        start, light, flags, flags2, gpsb, flags3, elapsed, _, _ = struct.unpack("<IHBBBBhBB", raw[:14])
        stages.setdefault(STAGES[flags2 & 15] if flags2 & 15 < len(STAGES) else str(flags2 & 15), t)
        if flags2 & 15 == 2 and not wait_bytes:
            wait_bytes = raw[:14].hex()
        colours.append((t, rgb565(light), flags2 & 15))
    # light changes: first status with the new colour (status packets arrive at 2 Hz: +-0.5 s resolution)
    changes = {}
    for t_prog, c in steps[1:]:
        want = rgb565(((c[0] >> 3) << 11) | ((c[1] >> 2) << 5) | (c[2] >> 3))
        changes[f"{t_prog:g}"] = next((round(t - t_prog, 2) for t, got, _ in colours if got == want and t > t_prog - 1), None)
    err, err_xy = [], []
    for t, g in gpi:
        tt = rel(t)
        if stages.get("performing") is not None and stages["performing"] < tt < (stages.get("landing") or 1e9):
            n, e = latlon_to_ne(home.latitude / 1e7, home.longitude / 1e7, g.lat / 1e7, g.lon / 1e7)
            x, y, z = (c / 1000.0 for c in traj.position_mm(tt))
            err.append(math.dist((n, e, g.relative_alt / 1000.0), (x, -y, z)))
            err_xy.append(math.hypot(n - x, e + y))
    texts = [mm.text for _, mm in probe.of("STATUSTEXT")]
    return {
        "firmware": kind, "ready_after_boot_s": round(ready_s, 1), "user1_user2_acks": acks,
        "mode_127_after_auth_s": round(mode127 - rel(t_auth - offset), 2) if mode127 is not None else None,
        "armed_s": armed, "liftoff_s": liftoff, "disarmed_s": disarmed,
        "stages_first_seen_s": {k: round(v, 2) for k, v in stages.items()},
        "status_bytes_waiting": wait_bytes, "light_change_late_s": changes,
        "tracking_rms_m": round(math.sqrt(sum(x * x for x in err) / len(err)), 3) if err else None,
        "tracking_max_m": round(max(err), 3) if err else None,
        # the fork's reported altitude drifts on the ground before its takeoff (see docs/sitl.md): horizontal
        "horizontal_rms_m": round(math.sqrt(sum(x * x for x in err_xy) / len(err_xy)), 3) if err_xy else None,
        "horizontal_max_m": round(max(err_xy), 3) if err_xy else None,
        "relative_alt_at_takeoff_m": next((g.relative_alt / 1000.0 for t, g in gpi
                                           if stages.get("takeoff") is not None and rel(t) >= stages["takeoff"]), None),
        "relative_alt_landed_m": gpi[-1][1].relative_alt / 1000.0 if gpi else None,
        "texts": [t for t in texts if "show" in t.lower() or "arm" in t.lower() or "land" in t.lower()][:12],
        "series": {
            "status": [(round(t, 3), struct.unpack_from("<h", raw, 10)[0], raw[7] & 15, rgb565(struct.unpack_from("<H", raw, 4)[0]))
                       for t, raw in status if t > -12],
            "relative_alt_m": [(round(rel(t), 2), g.relative_alt / 1000.0) for t, g in gpi if rel(t) > -12],
            "armed": [(round(rel(t), 2), bool(h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)) for t, h in hb if rel(t) > -12],
            "gps_offset_s": offset,
        },
    }


def main(argv: list[str] | None = None) -> int:
    """Run ours, then the fork; print both."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--arducopter", type=Path, help="the fork's SITL binary (build/sitl/bin/arducopter); none: ours only")
    p.add_argument("--defaults", type=Path, help="copter.parm (default: Tools/autotest/default_params/ above the binary)")
    p.add_argument("--only", choices=("ours", "fork"), help="run one of the two")
    p.add_argument("--port", type=int, default=14770)
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    data, steps = gentle_show()
    traj = parse_skyb(data).trajectory
    assert traj is not None
    results = []
    for kind in ("ours", "fork"):
        if kind == "fork" and args.arducopter is None or args.only not in (None, kind):
            continue
        probe = Probe(args.port)
        target: Ours | Fork = (Ours(args.port, data) if kind == "ours"
                               else Fork(args.arducopter, args.port, data, args.defaults))
        try:
            results.append(fly(kind, probe, traj.duration_s, steps, traj))
        finally:
            target.close()
            probe.m.close()
        print(json.dumps({k: v for k, v in results[-1].items() if k != "series"}), flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
