"""The same show flown on our JSBSim SITL and on stock ArduPilot Copter SITL, side by side.

Both fleets are flown by the ground station exactly as ``clipswarm rehearse`` flies them (pre-flight
with its stream requests and parameter sets, takeoff lead, setpoints at 10 Hz), in real time on the
wall clock, one after the other. ArduPilot: N instances of the binary given (stock ``copter.parm``,
serial0 to 127.0.0.1 only, nothing added at boot; ``gcs.ardupilot``); ours: ``clipswarm sitl`` with
the show's homes. Printed per fleet: closest pair flown, tracking RMS (mean and worst vehicle) and
max, horizontal / vertical RMS, the lag that best explains the tracking error, takeoff lag (from
NAV_TAKEOFF to leaving the ground, 0.3 m), LED timing (mean / max), landed. Run:

    nice .venv/bin/python bench/ardupilot_compare.py show.json --arducopter /path/to/arducopter [--json out.json]

Needs an ArduPilot Copter SITL build (it is not part of the repository or of CI).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs.ardupilot import ArduPilotFleet, parse_autopilot, wait_armable  # noqa: E402
from gcs.flightdata import FlightConfig, Role  # noqa: E402
from gcs.links import LinkConfig  # noqa: E402
from gcs.preflight import PreflightConfig  # noqa: E402
from gcs.rehearse import RehearsalConfig, SitlProcess  # noqa: E402
from gcs.session import Outputs, fly_show  # noqa: E402
from shows.io import read_show  # noqa: E402
from shows.model import Show  # noqa: E402
from shows.sampler import FleetSampler  # noqa: E402

#: height above which a vehicle has left the ground, m
LIFTOFF_M = 0.3


def _lag_s(t: np.ndarray, pos: np.ndarray, sampler: FleetSampler, mask: np.ndarray) -> float:
    """The delay (s, 0-1.5) by which the flown positions best match the plan: argmin of RMS over a grid."""
    best, best_rms = 0.0, np.inf
    for lag in np.arange(0.0, 1.51, 0.05):
        plan = np.stack([sampler.state(float(tk - lag))[0] for tk in t])
        err = np.linalg.norm(pos - plan, axis=2)[mask]
        rms = float(np.sqrt(np.mean(err**2))) if err.size else np.inf
        if rms < best_rms:
            best, best_rms = float(lag), rms
    return best


def metrics(show: Show, flight, report: dict, cfg: FlightConfig) -> dict:
    """What the table prints, from the flight's record and report."""
    rec = flight.record
    t = np.asarray(rec.t_s)
    pos = np.stack(rec.pos_enu_m).astype(np.float64)
    plan = np.stack(rec.plan_enu_m).astype(np.float64)
    role = np.stack(rec.role)
    lost = np.stack(rec.lost)
    shown = (role == Role.SHOW) & ~lost & np.isfinite(pos[..., 0])
    d = pos - plan
    h = np.hypot(d[..., 0], d[..., 1])[shown]
    v = np.abs(d[..., 2])[shown]
    liftoff = np.array([flight.roles.tl.liftoff_s[i] for i in range(show.drone_count)])
    lags, vs_plan = [], []
    for i in range(show.drone_count):
        up = np.flatnonzero(pos[:, i, 2] > LIFTOFF_M)
        planned = np.flatnonzero(plan[:, i, 2] > LIFTOFF_M)
        if len(up):
            lags.append(float(t[up[0]] - (liftoff[i] - cfg.takeoff_lead_s)))
            if len(planned):
                vs_plan.append(float(t[up[0]] - t[planned[0]]))
    track = report["tracking"]
    rms = [v_["rms_m"] for v_ in track.values() if v_["rms_m"] is not None]
    led = report.get("led_timing") or {}
    cp = report.get("closest_pair") or {}
    return {
        "landed": bool(report.get("landed")),
        "closest_pair_m": cp.get("distance_m"),
        "tracking_rms_mean_m": round(float(np.mean(rms)), 3) if rms else None,
        "tracking_rms_worst_m": round(float(np.max(rms)), 3) if rms else None,
        "tracking_max_m": report["tracking_summary"]["max_m"],
        "horizontal_rms_m": round(float(np.sqrt(np.mean(h**2))), 3) if h.size else None,
        "vertical_rms_m": round(float(np.sqrt(np.mean(v**2))), 3) if v.size else None,
        "lag_s": round(_lag_s(t, pos, FleetSampler(show), shown), 2),
        "takeoff_lag_s": round(float(np.mean(lags)), 2) if lags else None,
        "liftoff_vs_plan_s": round(float(np.mean(vs_plan)), 2) if vs_plan else None,
        "led_mean_s": led.get("mean_abs_s"),
        "led_max_s": led.get("max_abs_s"),
        "led_missed": led.get("missed"),
    }


def fly(show: Show, addresses: list, cfg: FlightConfig, report_path: Path | None) -> tuple[dict, object]:
    """Fly ``show`` on ``addresses``; (report, flight)."""
    holder: dict = {}

    def keep(f) -> None:
        if f is not None:
            holder["flight"] = f

    out = fly_show(show, addresses, None, cfg, PreflightConfig(connect_timeout_s=30.0), LinkConfig(),
                   Outputs(report_path), on_flight=keep)
    return out.report, holder["flight"]


def run_ours(show_path: Path, show: Show, cfg: FlightConfig, port: int, out: Path | None) -> dict:
    """Our JSBSim SITL, real time, the show's homes."""
    with tempfile.TemporaryDirectory(prefix="apcmp-") as tmp:
        control = Path(tmp) / "faults.ctl"
        control.write_text("", encoding="utf-8")
        rcfg = RehearsalConfig(speedup=1.0, base_port=port)
        with SitlProcess(show_path, show.drone_count, rcfg, control):  # no streams until asked, as ArduPilot
            addresses = [("127.0.0.1", port + i) for i in range(show.drone_count)]
            report, flight = fly(show, addresses, cfg, out)
    return metrics(show, flight, report, cfg)


def run_ardupilot(binary: Path, show: Show, cfg: FlightConfig, port: int, out: Path | None) -> dict:
    """ArduPilot SITL, one instance per drone, stock parameters."""
    with ArduPilotFleet(binary, show, port) as fleet:
        t0 = time.monotonic()
        wait_armable(fleet.addresses(), 240.0)
        print(f"ArduPilot: armable after {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
        report, flight = fly(show, fleet.addresses(), cfg, out)
    return metrics(show, flight, report, cfg)


ROWS = [
    ("landed", "landed", "{}"),
    ("closest pair flown (m)", "closest_pair_m", "{:.3f}"),
    ("tracking RMS, mean over vehicles (m)", "tracking_rms_mean_m", "{:.3f}"),
    ("tracking RMS, worst vehicle (m)", "tracking_rms_worst_m", "{:.3f}"),
    ("tracking max (m)", "tracking_max_m", "{:.3f}"),
    ("horizontal RMS (m)", "horizontal_rms_m", "{:.3f}"),
    ("vertical RMS (m)", "vertical_rms_m", "{:.3f}"),
    ("lag that best explains the error (s)", "lag_s", "{:.2f}"),
    ("takeoff lag: NAV_TAKEOFF to 0.3 m (s)", "takeoff_lag_s", "{:.2f}"),
    ("liftoff vs plan (s)", "liftoff_vs_plan_s", "{:+.2f}"),
    ("LED timing mean / max (s)", ("led_mean_s", "led_max_s"), "{:.3f} / {:.3f}"),
]


def table(results: dict[str, dict]) -> str:
    """A Markdown table, one column per fleet."""
    names = list(results)
    lines = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, key, fmt in ROWS:
        cells = []
        for n in names:
            r = results[n]
            vals = [r.get(k) for k in key] if isinstance(key, tuple) else [r.get(key)]
            cells.append("-" if any(x is None for x in vals) else fmt.format(*vals))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Fly the show on both fleets and print the comparison."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("show", type=Path)
    ap.add_argument("--arducopter", required=True, help="path of an ArduPilot Copter SITL binary (build/sitl/bin/arducopter)")
    ap.add_argument("--base-port", type=int, default=14650)
    ap.add_argument("--only", choices=("ours", "ardupilot"), help="fly one fleet only")
    ap.add_argument("--no-accel-ff", action="store_true", help="setpoints without the acceleration feed-forward")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--reports", type=Path, help="folder for each flight's report (JSON + PNG)")
    args = ap.parse_args(argv)
    binary = parse_autopilot(f"arducopter:{args.arducopter}")
    show = read_show(args.show)
    cfg = FlightConfig(accel_ff=not args.no_accel_ff)
    rep = (lambda name: args.reports / f"{name}.json") if args.reports else (lambda name: None)
    if args.reports:
        args.reports.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    if args.only != "ardupilot":
        results["our SITL"] = run_ours(args.show, show, cfg, args.base_port, rep("ours"))
        print(json.dumps(results["our SITL"]), file=sys.stderr, flush=True)
    if args.only != "ours":
        results["ArduPilot 4.5.7 SITL"] = run_ardupilot(binary, show, cfg, args.base_port + 50, rep("ardupilot"))
        print(json.dumps(results["ArduPilot 4.5.7 SITL"]), file=sys.stderr, flush=True)
    print(f"show: {args.show.name}, {show.drone_count} drones, {show.duration_s:.1f} s; "
          f"acceleration feed-forward {'on' if cfg.accel_ff else 'off'}")
    print(table(results))
    if args.json:
        args.json.write_text(json.dumps({"show": str(args.show), "accel_ff": cfg.accel_ff, **results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
