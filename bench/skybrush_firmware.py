"""A show flown onboard (``--mode onboard``) on Skybrush's real firmware, and on our SITL: what differs.

Skybrush's ArduPilot fork (skybrush-io/ardupilot, branch CMCopter-4.5) built as SITL is started as N
instances (one per drone, homes from the show, stock ``copter.parm``, serial0 to 127.0.0.1, serial1/2 off
so that nothing listens beyond loopback); the ground station flies them exactly as ``clipswarm fly --mode
onboard`` does (pre-flight, ``.skyb`` upload by MAVLink FTP, origin by USER_2, reload, DRONE_SHOW, one start
time, monitoring). Then the same show is flown the same way on our JSBSim SITL (``clipswarm sitl``, real
time). Before each flight a probe of vehicle 1 asks what a ground station would meet: the streams sent
unasked, the show status's GPS fields, each vehicle's GPS clock against the wall clock (SYSTEM_TIME),
USER_1 and USER_2 as COMMAND_LONG, SHOW_START_MSEC. During the fork's flight the simulator's truth
(SIM_STATE) is recorded beside what the vehicle reports.

Printed per fleet: upload time, start spread (first stage TAKEOFF and liftoff, vehicle minus vehicle),
arming lead, closest pair, all landed, tracking RMS, the altitude the vehicle believes against the
simulator's (fork); then every behaviour that differs. Not a test (it needs a fork build, which is not part
of the repository):

    nice .venv/bin/python bench/skybrush_firmware.py --arducopter /work/sbfw/build/sitl/bin/arducopter \\
        [show.json] [--only fork|ours] [--json out.json] [--reports DIR]

Without a show, a synthetic 3-drone show (circle, triangle) is composed into a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from gcs import showproto as sp  # noqa: E402
from gcs.ardupilot import ArduPilotFleet, parse_autopilot, wait_armable  # noqa: E402
from gcs.flightdata import FlightConfig  # noqa: E402
from gcs.links import LinkConfig  # noqa: E402
from gcs.preflight import PreflightConfig  # noqa: E402
from gcs.rehearse import RehearsalConfig, SitlProcess  # noqa: E402
from gcs.session import Outputs, fly_show  # noqa: E402
from shows.io import read_show  # noqa: E402
from shows.model import Show  # noqa: E402

#: height above which a vehicle has left the ground, m
LIFTOFF_M = 0.3
SIM_STATE_ID = 108


class ForkFleet(ArduPilotFleet):
    """ArduPilotFleet with SERIAL1/2 off: ArduPilot SITL's defaults are TCP servers on every interface."""

    def __init__(self, binary: Path, show: Show, base_port: int, instance_offset: int = 20) -> None:
        super().__init__(binary, show, base_port)
        self.instance_offset = instance_offset

    def command(self, i: int, home: tuple[float, float, float, float]) -> list[str]:
        cmd = super().command(i, home) + ["--serial1", "none:1", "--serial2", "none:2"]
        # SITL's own ports (RC in 5501 + 10 I, simulator 9002 + 10 I) clear of other SITLs on the machine
        cmd[cmd.index("-I") + 1] = str(i + self.instance_offset)
        return cmd


# ---------------------------------------------------------------------- probe
def _connect(kind: str, port: int):
    return mavutil.mavlink_connection(f"{kind}:127.0.0.1:{port}", source_system=254, source_component=190,
                                      dialect="ardupilotmega")


def _pump(m, seconds: float, until=None, beat: bool = False):
    end, next_beat = time.time() + seconds, 0.0
    while time.time() < end:
        if beat and time.time() >= next_beat:
            m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_beat = time.time() + 1.0
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is not None and msg.get_type() != "BAD_DATA":
            yield msg
            if until is not None and until(msg):
                return


def unasked_streams(addresses: list[tuple[str, str, int]], seconds: float = 8.0) -> dict:
    """Vehicle 1's messages per second with nothing asked (our GCS heartbeat only), right after boot."""
    kind, _, port = addresses[0]
    m = _connect(kind, port)
    try:
        msgs = [msg for msg in _pump(m, seconds + 60, beat=True, until=lambda x: x.get_type() == "HEARTBEAT")]
        if not msgs:
            return {}
        t0 = time.time()
        counts = Counter(msg.get_type() for msg in _pump(m, seconds, beat=True) if msg.get_srcSystem() == 1)
        span = time.time() - t0
        return {k: round(v / span, 1) for k, v in sorted(counts.items())}
    finally:
        m.close()


def _ack(m, sysid: int, cmd: int, *params: float) -> str | None:
    """COMMAND_LONG ``cmd``; its MAV_RESULT name (None: no answer in 3 s)."""
    p = list(params) + [0.0] * (7 - len(params))
    m.mav.command_long_send(sysid, 1, cmd, 0, *p)
    for msg in _pump(m, 3.0, until=lambda x: x.get_type() == "COMMAND_ACK" and x.command == cmd):
        if msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
            return mavlink.enums["MAV_RESULT"][msg.result].name.replace("MAV_RESULT_", "")
    return None


def _param(m, sysid: int, name: str) -> float | None:
    """PARAM_REQUEST_READ ``name``; its value (None: no answer in 2 s, i.e. no such parameter)."""
    m.mav.param_request_read_send(sysid, 1, name.encode(), -1)
    for msg in _pump(m, 2.0, until=lambda x: x.get_type() == "PARAM_VALUE" and x.param_id == name):
        if msg.get_type() == "PARAM_VALUE" and msg.param_id == name:
            return float(msg.param_value)
    return None


def _probe_vehicle(m, sysid: int) -> dict:
    """The show status's fields and the command answers of one vehicle."""
    out: dict = {}
    status = [msg for msg in _pump(m, 3.0, beat=True, until=lambda x: x.get_type() == "DATA16"
                                   and x.type == sp.STATUS_PACKET_TYPE) if msg.get_type() == "DATA16"]
    if status:
        s = sp.decode_status(bytes(status[-1].data[: status[-1].len]))
        out["status_gps_fix"], out["status_satellites"] = s.gps_fix, s.satellites
        out["status_boot_count_mod4"] = bytes(status[-1].data)[9] & 0x03
        out["status_len"] = int(status[-1].len)
    out["USER_1_reload_as_COMMAND_LONG"] = _ack(m, sysid, mavlink.MAV_CMD_USER_1, 0)
    out["USER_1_code_7"] = _ack(m, sysid, mavlink.MAV_CMD_USER_1, 7)
    out["USER_2_as_COMMAND_LONG_deg"] = _ack(m, sysid, mavlink.MAV_CMD_USER_2, 0, 0, 0, 0, -35.3632621, 149.1652374,
                                             sp.AMSL_UNSET_MM)
    out["SHOW_ORIGIN_LAT_after_it"] = _param(m, sysid, "SHOW_ORIGIN_LAT")
    out["SHOW_START_MSEC_exists"] = _param(m, sysid, "SHOW_START_MSEC") is not None
    return out


def probe(addresses: list[tuple[str, str, int]]) -> dict:
    """Clocks of every vehicle; status fields and command answers of vehicle 1 (see the module doc)."""
    out: dict = {"clock_minus_wall_s": {}}
    for k, (kind, _, port) in enumerate(addresses):
        sysid = k + 1
        m = _connect(kind, port)
        try:
            # udpin learns where to send from the vehicle's first packet: nothing goes out before it
            for _ in _pump(m, 10.0, beat=True,
                           until=lambda x, s=sysid: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == s):
                pass
            for msg_id, hz in ((mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, 2.0), (mavlink.MAVLINK_MSG_ID_DATA16, 2.0)):
                m.mav.command_long_send(sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz,
                                        0, 0, 0, 0, 0)
            offsets = [msg.time_unix_usec / 1e6 - time.time() for msg in
                       _pump(m, 4.0, beat=True) if msg.get_type() == "SYSTEM_TIME" and msg.time_unix_usec > 0]
            out["clock_minus_wall_s"][sysid] = round(float(np.median(offsets)), 3) if offsets else None
            if sysid == 1:
                out.update(_probe_vehicle(m, sysid))
        finally:
            m.close()
    vals = [v for v in out["clock_minus_wall_s"].values() if v is not None]
    out["clock_spread_s"] = round(max(vals) - min(vals), 3) if vals else None
    return out


# ---------------------------------------------------------------------- flight
class Watch:
    """Per tick: each vehicle's show stage and armed state (changes), and (``truth``: ArduPilot SITL only,
    ours does not send it) the simulator's altitude (SIM_STATE)."""

    def __init__(self, truth: bool = False) -> None:
        self.want_truth = truth
        self.flight = None
        self.stages: list[tuple[float, int, str]] = []
        self.armed: list[tuple[float, int, bool]] = []
        self.truth: dict[int, list[tuple[float, float, float]]] = {}
        self._sim: dict[int, float] = {}
        self._last: dict[tuple[int, str], object] = {}

    def on_flight(self, flight) -> None:
        if flight is None:
            return
        self.flight = flight
        for link in flight.fleet.links if self.want_truth else ():
            orig = link._update

            def update(msg, now, _orig=orig, _sysid=link.sysid):
                if msg.get_msgId() == SIM_STATE_ID:
                    self._sim[_sysid] = float(msg.alt)
                _orig(msg, now)

            link._update = update
            flight.fleet.send_command(link.sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (SIM_STATE_ID, 2e5))

    def on_tick(self, t: float) -> None:
        f = self.flight
        if f is None:
            return
        for i, link in enumerate(f.fleet.links):
            s = f.status(i)
            if s is not None and self._last.get((i, "stage")) != s.stage:
                self._last[(i, "stage")] = s.stage
                self.stages.append((round(t, 2), link.sysid, s.stage.name))
            if self._last.get((i, "armed")) != link.state.armed:
                self._last[(i, "armed")] = link.state.armed
                self.armed.append((round(t, 2), link.sysid, link.state.armed))
            if link.sysid in self._sim and link.state.pos_ned_m is not None:
                self.truth.setdefault(link.sysid, []).append((t, -link.state.pos_ned_m[2], self._sim[link.sysid]))

    def first(self, sysid: int, stage: str) -> float | None:
        return next((t for t, s, st in self.stages if s == sysid and st == stage), None)


def fly(show: Show, addresses: list, report_path: Path | None, watch: Watch) -> dict:
    out = fly_show(show, addresses, None, FlightConfig(mode="onboard"), PreflightConfig(connect_timeout_s=60.0),
                   LinkConfig(), Outputs(report_path), on_flight=watch.on_flight, on_tick=watch.on_tick)
    return out.report


def metrics(show: Show, report: dict, watch: Watch) -> dict:
    f = watch.flight
    rec = f.record
    t = np.asarray(rec.t_s)
    pos = np.stack(rec.pos_enu_m).astype(np.float64)
    n = show.drone_count
    sysids = list(rec.sysids)
    planned = np.array([f.roles.tl.liftoff_s[i] for i in range(n)])
    liftoff, takeoff_stage, performing, arm_lead, land_to_disarm = [], [], [], [], []
    for i, sysid in enumerate(sysids):
        up = np.flatnonzero(pos[:, i, 2] > LIFTOFF_M)
        liftoff.append(float(t[up[0]] - planned[i]) if len(up) else math.nan)
        to = watch.first(sysid, "TAKEOFF")
        takeoff_stage.append(to - planned[i] if to is not None else math.nan)
        pf = watch.first(sysid, "PERFORMING")
        performing.append(pf - to if pf is not None and to is not None else math.nan)
        armed_at = next((tt for tt, s, a in watch.armed if s == sysid and a), None)
        arm_lead.append(to - armed_at if to is not None and armed_at is not None else math.nan)
        ld = watch.first(sysid, "LANDING")
        disarmed = next((tt for tt, s, a in watch.armed if s == sysid and not a and ld is not None and tt >= ld), None)
        land_to_disarm.append(disarmed - ld if disarmed is not None and ld is not None else math.nan)

    def spread(xs: list[float]) -> float | None:
        v = [x for x in xs if math.isfinite(x)]
        return round(max(v) - min(v), 2) if v else None

    def mean(xs: list[float]) -> float | None:
        v = [x for x in xs if math.isfinite(x)]
        return round(float(np.mean(v)), 2) if v else None

    belief_err, belief_end, truth_top, believed_top = [], [], [], []
    for rows in watch.truth.values():
        arr = np.asarray(rows)
        ground = arr[0, 2]  # SIM_STATE altitude AMSL on the ground at the start
        err = arr[:, 1] - (arr[:, 2] - ground)
        belief_err.append(float(np.max(np.abs(err))))
        belief_end.append(float(err[-1]))
        truth_top.append(float(np.max(arr[:, 2] - ground)))
        believed_top.append(float(np.max(arr[:, 1])))
    onb = report.get("onboard") or {}
    cp = report.get("closest_pair") or {}
    return {
        "landed": bool(report.get("landed")),
        "flown": bool(report.get("flown")),
        "upload_s": onb.get("upload_s"),
        "upload_bytes": onb.get("upload_bytes"),
        "start_spread_takeoff_stage_s": spread(takeoff_stage),
        "start_spread_liftoff_s": spread(liftoff),
        "takeoff_stage_vs_plan_s": mean(takeoff_stage),
        "takeoff_stage_vs_plan_per_vehicle_s": [round(float(x), 2) if math.isfinite(x) else None
                                                for x in takeoff_stage],
        "liftoff_vs_plan_s": mean(liftoff),
        "arm_lead_s": mean(arm_lead),
        "takeoff_to_performing_s": mean(performing),
        "landing_to_disarmed_s": mean(land_to_disarm),
        "closest_pair_m": cp.get("distance_m"),
        "tracking_rms_mean_m": report["tracking_summary"]["rms_m_mean"],
        "tracking_max_m": report["tracking_summary"]["max_m"],
        "altitude_belief_error_max_m": round(max(belief_err), 2) if belief_err else None,
        "altitude_belief_error_end_m": round(float(np.mean(belief_end)), 2) if belief_end else None,
        "highest_believed_m": round(max(believed_top), 2) if believed_top else None,
        "highest_true_m": round(max(truth_top), 2) if truth_top else None,
        "planned_top_m": round(float(np.nanmax(np.stack(rec.plan_enu_m)[..., 2])), 2),
        "missed_start": onb.get("missed_start"),
        "stages": watch.stages,
    }


def _clock_corrected(res: dict) -> dict:
    """Stage TAKEOFF vs the plan on each vehicle's own GPS clock (the wall-clock figure less its clock's lag)."""
    per, clocks = res.get("takeoff_stage_vs_plan_per_vehicle_s") or [], res.get("clock_minus_wall_s") or {}
    fixed = [x + clocks[k + 1] for k, x in enumerate(per) if x is not None and clocks.get(k + 1) is not None]
    res["takeoff_stage_vs_plan_own_clock_s"] = round(float(np.mean(fixed)), 2) if fixed else None
    return res


def run_fork(binary: Path, show: Show, port: int, out: Path | None) -> dict:
    with ForkFleet(binary, show, port) as fleet:
        streams = unasked_streams(fleet.addresses())
        t0 = time.monotonic()
        wait_armable(fleet.addresses(), 240.0)
        print(f"fork: armable after {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
        prof = probe(fleet.addresses())
        watch = Watch(truth=True)
        report = fly(show, fleet.addresses(), out, watch)
    return _clock_corrected({"unasked_streams": streams, **prof, **metrics(show, report, watch)})


def run_ours(show_path: Path, show: Show, port: int, out: Path | None) -> dict:
    with tempfile.TemporaryDirectory(prefix="sbfw-ours-") as tmp:
        control = Path(tmp) / "faults.ctl"
        control.write_text("", encoding="utf-8")
        proc = SitlProcess(show_path, show.drone_count, RehearsalConfig(speedup=1.0, base_port=port), control)
        proc.cmd.append("--skybrush-streams")  # the fork's unasked streams, as the fork boots
        with proc:
            addresses = [("udpout", "127.0.0.1", port + i) for i in range(show.drone_count)]
            streams = unasked_streams(addresses)
            prof = probe(addresses)
            watch = Watch()
            report = fly(show, [("127.0.0.1", port + i) for i in range(show.drone_count)], out, watch)
    return _clock_corrected({"unasked_streams": streams, **prof, **metrics(show, report, watch)})


ROWS = [
    ("all landed", "landed", "{}"),
    ("upload time, all vehicles (s)", "upload_s", "{:.2f}"),
    ("start spread: stage TAKEOFF (s)", "start_spread_takeoff_stage_s", "{:.2f}"),
    ("start spread: liftoff 0.3 m (s)", "start_spread_liftoff_s", "{:.2f}"),
    ("stage TAKEOFF vs the plan's liftoff (s)", "takeoff_stage_vs_plan_s", "{:+.2f}"),
    ("  the same on the vehicle's own GPS clock (s)", "takeoff_stage_vs_plan_own_clock_s", "{:+.2f}"),
    ("  per vehicle, wall clock (s)", "takeoff_stage_vs_plan_per_vehicle_s", "{}"),
    ("liftoff (reported height > 0.3 m) vs the plan's (s)", "liftoff_vs_plan_s", "{:+.2f}"),
    ("armed before stage TAKEOFF (s)", "arm_lead_s", "{:.2f}"),
    ("TAKEOFF to PERFORMING (s)", "takeoff_to_performing_s", "{:.2f}"),
    ("LANDING to disarmed (s)", "landing_to_disarmed_s", "{:.2f}"),
    ("closest pair flown (m)", "closest_pair_m", "{:.3f}"),
    ("tracking RMS mean (m)", "tracking_rms_mean_m", "{:.3f}"),
    ("tracking max (m)", "tracking_max_m", "{:.3f}"),
    ("altitude believed - simulator's, max (m)", "altitude_belief_error_max_m", "{:.2f}"),
    ("  the same, landed at the end (m)", "altitude_belief_error_end_m", "{:+.2f}"),
    ("highest: planned / believed / simulator's (m)", ("planned_top_m", "highest_believed_m", "highest_true_m"),
     "{:.1f} / {:.1f} / {:.1f}"),
    ("GPS clock - wall clock, spread (s)", "clock_spread_s", "{:.3f}"),
    ("status GPS fix / satellites", ("status_gps_fix", "status_satellites"), "{} / {}"),
    ("status boot count mod 4", "status_boot_count_mod4", "{}"),
    ("USER_1 reload as COMMAND_LONG", "USER_1_reload_as_COMMAND_LONG", "{}"),
    ("USER_1 code 7", "USER_1_code_7", "{}"),
    ("USER_2 as COMMAND_LONG (degrees)", "USER_2_as_COMMAND_LONG_deg", "{}"),
    ("  SHOW_ORIGIN_LAT after it", "SHOW_ORIGIN_LAT_after_it", "{:.0f}"),
    ("SHOW_START_MSEC exists", "SHOW_START_MSEC_exists", "{}"),
]

#: how far apart two numbers may be and still count as the same behaviour
TOLERANCE = {"upload_s": 1.0, "start_spread_takeoff_stage_s": 0.3, "start_spread_liftoff_s": 0.3,
             "takeoff_stage_vs_plan_s": 0.3, "takeoff_stage_vs_plan_own_clock_s": 0.3, "liftoff_vs_plan_s": 0.5, "arm_lead_s": 0.3,
             "takeoff_to_performing_s": 1.0, "landing_to_disarmed_s": 1.0, "closest_pair_m": 0.3,
             "tracking_rms_mean_m": 0.2, "tracking_max_m": 0.5, "clock_spread_s": 0.2,
             "SHOW_ORIGIN_LAT_after_it": 0.5}


def _cell(r: dict, key, fmt: str) -> str:
    vals = [r.get(k) for k in key] if isinstance(key, tuple) else [r.get(key)]
    return "-" if any(x is None for x in vals) else fmt.format(*vals)


def table(results: dict[str, dict]) -> str:
    names = list(results)
    lines = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, key, fmt in ROWS:
        lines.append(f"| {label} | " + " | ".join(_cell(results[n], key, fmt) for n in names) + " |")
    return "\n".join(lines)


def differences(fork: dict, ours: dict) -> list[str]:
    """Every row (and unasked stream) where the two fleets behave differently."""
    out = []
    for label, key, fmt in ROWS:
        if key == "takeoff_stage_vs_plan_per_vehicle_s":  # includes each clock's lag: the own-clock row compares
            continue
        a, b = _cell(fork, key, fmt), _cell(ours, key, fmt)
        if isinstance(key, str) and key in TOLERANCE and isinstance(fork.get(key), (int, float)) \
                and isinstance(ours.get(key), (int, float)) and not isinstance(fork.get(key), bool):
            if abs(float(fork[key]) - float(ours[key])) <= TOLERANCE[key]:
                continue
        elif a == b:
            continue
        out.append(f"{label.strip()}: fork {a}, ours {b}")
    sa, sb = fork.get("unasked_streams") or {}, ours.get("unasked_streams") or {}
    for name in sorted(set(sa) | set(sb)):
        ra, rb = sa.get(name, 0.0), sb.get(name, 0.0)
        if (ra == 0.0) != (rb == 0.0) or abs(ra - rb) > max(0.5, 0.25 * max(ra, rb)):
            out.append(f"unasked {name}: fork {ra} /s, ours {rb} /s")
    fs = [s for _, sysid, s in fork.get("stages", []) if sysid == 1]
    os_ = [s for _, sysid, s in ours.get("stages", []) if sysid == 1]
    if fs != os_:
        out.append(f"show stages of vehicle 1: fork {' > '.join(fs)}; ours {' > '.join(os_)}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("show", type=Path, nargs="?", help="show file (default: a synthetic 3-drone show)")
    ap.add_argument("--arducopter", required=True, help="Skybrush fork SITL binary (build/sitl/bin/arducopter)")
    ap.add_argument("--base-port", type=int, default=14850)
    ap.add_argument("--only", choices=("fork", "ours"), help="fly one fleet only")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--reports", type=Path, help="folder for each flight's report (JSON + PNG)")
    args = ap.parse_args(argv)
    binary = parse_autopilot(f"arducopter:{args.arducopter}")
    with tempfile.TemporaryDirectory(prefix="sbfw-show-") as tmp:
        show_path = args.show
        if show_path is None:
            show_path = Path(tmp) / "synthetic3.json"
            subprocess.run([sys.executable, "-m", "planner.compose.synthetic", "--drones", "3", "--shapes",
                            "circle,triangle", "--out", str(show_path)], check=True, capture_output=True,
                           cwd=Path(__file__).resolve().parents[1])
        show = read_show(show_path)
        rep = (lambda name: args.reports / f"{name}.json") if args.reports else (lambda name: None)
        if args.reports:
            args.reports.mkdir(parents=True, exist_ok=True)
        results: dict[str, dict] = {}
        if args.only != "ours":
            results["Skybrush fork SITL"] = run_fork(binary, show, args.base_port, rep("fork"))
            print(json.dumps(results["Skybrush fork SITL"]), file=sys.stderr, flush=True)
        if args.only != "fork":
            results["our SITL"] = run_ours(show_path, show, args.base_port + 50, rep("ours"))
            print(json.dumps(results["our SITL"]), file=sys.stderr, flush=True)
    print(f"show: {show.title}, {show.drone_count} drones, {show.duration_s:.1f} s, flown onboard")
    print(table(results))
    if len(results) == 2:
        diffs = differences(results["Skybrush fork SITL"], results["our SITL"])
        print("\nbehaviour differences (fork vs ours):")
        print("\n".join(f"- {d}" for d in diffs) if diffs else "- none beyond the tolerances")
    if args.json:
        args.json.write_text(json.dumps({"show": str(show_path), **results}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
