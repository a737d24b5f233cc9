"""Onboard mode at scale (issue 17 item 4): N JSBSim vehicles in lock step (``clipswarm sitl --lockstep``
as ``clipswarm rehearse`` starts it), the ground station in this process flying a synthetic grid show
onboard (.skyb over MAVLink FTP, DATA16 start and status), per size:

- upload time for the whole fleet (the flight report's ``onboard.upload_s``),
- start-time spread: each vehicle's show start bracketed from its status packets (DATA16 ``elapsed``,
  whole seconds, against the show time it arrived at), latest minus earliest, as bounds,
- GCS CPU (this process's ``time.process_time``, every thread): whole run and monitoring only, per
  vehicle per show second, and the share of one core while monitoring,
- the SITL's real-time factor (its final line), all landed, closest pair flown, SITL crashes.

The show: ``grid_show(n)``, n drones on a square grid 4 m apart (homes), all take off to 6 m, slide 4 m
north together, hold 2 s, come back and land (23 s; as tests/gcs/showkit.line_show, on a grid). No planner.
``--show FILE`` adds a planned show (its drone count is the size), e.g. the 1,000-drone one.

More than 250 vehicles are several MAVLink networks of 250 (vehicle k: network k // 250, sysid k % 250 + 1,
each on its own port), on both sides, as ``clipswarm rehearse`` runs them. Per size also: the SITL
fleet's peak memory (its processes' RSS, sampled) and the wall time.

    nice -n 10 .venv/bin/python bench/onboard_scale.py --sizes 100,300 [--profile prof.txt]
    flock /tmp/clipswarm-heavy.lock nice -n 5 .venv/bin/python bench/onboard_scale.py --sizes '' \
        --show big.json --speedup 0.25
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import math
import pstats
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs import showproto as sp  # noqa: E402
from gcs.flightdata import FlightConfig  # noqa: E402
from gcs.links import LinkConfig  # noqa: E402
from gcs.preflight import PreflightConfig  # noqa: E402
from gcs.rehearse import RehearsalConfig, SitlProcess  # noqa: E402
from gcs.session import Outputs, fly_show  # noqa: E402
from shows.io import read_show, write_show  # noqa: E402
from shows.model import Drone, LightProgram, SafetyEnvelope, Show, Trajectory  # noqa: E402
from tests.ports import free_udp_base  # noqa: E402


def fleet_rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` and its children (Linux /proc), MB; NaN when unreadable."""
    total, todo, seen = 0, [pid], set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue
    return total / 1024.0 if seen else math.nan


def grid_show(n: int, spacing_m: float = 4.0, alt_m: float = 6.0, move_m: float = 4.0, hold_s: float = 2.0) -> Show:
    """n drones on a square grid ``spacing_m`` apart: up to ``alt_m``, all +y by ``move_m``, hold, back, land."""
    cols = max(1, math.ceil(math.sqrt(n)))
    t = np.array([0.0, 5.0, 10.0, 10.0 + hold_s, 16.0 + hold_s, 21.0 + hold_s])
    drones = []
    for i in range(n):
        home = np.array([(i % cols) * spacing_m, (i // cols) * spacing_m, 0.0])
        up = home + [0, 0, alt_m]
        out = up + [0, move_m, 0]
        traj = Trajectory(t.copy(), np.array([home, up, out, out, up, home]), np.zeros((6, 3)))
        lights = LightProgram(np.array([0.0, 5.0, 10.0 + hold_s]),
                              np.array([[0, 0, 255], [255, 0, 0], [0, 255, 0]]), np.array([False, False, False]))
        drones.append(Drone(i, (float(home[0]), float(home[1]), 0.0), traj, lights))
    return Show(tuple(drones), safety=SafetyEnvelope(), title=f"grid of {n}")


class StartSampler:
    """Brackets each vehicle's show start from its status packets: a packet that arrived at show time a
    saying ``elapsed`` e (whole seconds, truncated towards zero) puts the start in (a - e - 1, a - e] for e > 0."""

    def __init__(self) -> None:
        self.flight = None
        self.lo: np.ndarray | None = None
        self.hi: np.ndarray | None = None
        self.seen: np.ndarray | None = None
        self.cpu_show0: float | None = None
        self.t_show0: float | None = None
        self.wall_show0: float | None = None
        self.cpu_last = 0.0
        self.t_last = 0.0
        self.wall_last = 0.0
        self.ticks = 0
        self.own_cpu_s = 0.0
        #: the SITL fleet's process id (for its memory) and the peak seen
        self.sitl_pid: int | None = None
        self.rss_peak_mb = 0.0
        self._rss_next = 0.0

    def on_flight(self, f) -> None:  # noqa: ANN001 - gcs.flight.Flight or None
        if f is None:
            return
        self.flight = f
        n = len(f.fleet.links)
        self.lo, self.hi = np.full(n, -np.inf), np.full(n, np.inf)
        self.seen = np.full(n, -np.inf)

    def on_tick(self, t: float) -> None:
        c0 = time.process_time()
        try:
            self._sample(t)
        finally:
            if self.cpu_show0 is not None:
                self.own_cpu_s += time.process_time() - c0  # the bench's own cost, left out of the GCS's

    def _sample(self, t: float) -> None:
        f = self.flight
        assert f is not None and self.lo is not None and self.hi is not None and self.seen is not None
        self.ticks += 1
        if t >= 0.0 and self.cpu_show0 is None:
            self.cpu_show0, self.t_show0, self.wall_show0 = time.process_time(), t, time.monotonic()
        self.cpu_last, self.t_last, self.wall_last = time.process_time(), t, time.monotonic()
        now = time.monotonic()
        if self.sitl_pid is not None and now >= self._rss_next:
            self._rss_next = now + 5.0
            self.rss_peak_mb = max(self.rss_peak_mb, fleet_rss_mb(self.sitl_pid))
        for i, link in enumerate(f.fleet.links):
            st = link.state
            if st.show_status is None or st.show_status_wall_s == self.seen[i]:
                continue
            self.seen[i] = st.show_status_wall_s
            s = sp.decode_status(st.show_status)
            if s.start_tow_s is None or not -5 <= s.elapsed_s <= 30:
                continue
            arrived = t - max(0.0, now - st.show_status_wall_s) * f.cfg.speedup
            # the firmware truncates towards zero (C's int cast): e > 0 says [e, e+1), e < 0 (e-1, e], 0 (-1, 1)
            e = s.elapsed_s
            self.lo[i] = max(self.lo[i], arrived - e - (1.0 if e >= 0 else 0.0))
            self.hi[i] = min(self.hi[i], arrived - e + (1.0 if e <= 0 else 0.0))


def run_size(n: int, speedup: float, control_hz: float, status_hz: float, profile: Path | None,
             show_path: Path | None = None, reports: Path | None = None) -> dict:
    """One rehearsal onboard of ``grid_show(n)`` (or of the show in ``show_path``, n its drones); the figures."""
    with tempfile.TemporaryDirectory(prefix="onboard-scale-") as tmp:
        path = Path(tmp) / "grid.json"
        if show_path is None:
            write_show(grid_show(n), path)
        else:
            path = show_path
        ctl = Path(tmp) / "faults.ctl"
        ctl.write_text("")
        base = free_udp_base(n)
        sitl = SitlProcess(path, n, RehearsalConfig(speedup=speedup, base_port=base, start_timeout_s=900.0), ctl)
        sitl.cmd += ["--control-hz", f"{control_hz:g}"]
        sampler = StartSampler()
        w0 = time.monotonic()
        with sitl:
            w_ready = time.monotonic()
            assert sitl.proc is not None
            sampler.sitl_pid = sitl.proc.pid
            sampler.rss_peak_mb = fleet_rss_mb(sitl.proc.pid)
            cfg = FlightConfig(mode="onboard", speedup=speedup, clock="vehicle")
            cfg = dataclasses.replace(cfg, onboard=dataclasses.replace(cfg.onboard, status_hz=status_hz))
            prof = cProfile.Profile() if profile else None
            cpu0 = time.process_time()
            w_fly = time.monotonic()
            if prof:
                prof.enable()
            out = fly_show(read_show(path), [("127.0.0.1", base + i) for i in range(n)], None, cfg,
                           PreflightConfig(), LinkConfig(),
                           Outputs((reports / f"onboard-{n}.json") if reports else Path(tmp) / "report.json"),
                           on_flight=sampler.on_flight, on_tick=sampler.on_tick)
            if prof:
                prof.disable()
            cpu_fly = time.process_time() - cpu0
            w_flown = time.monotonic() - w_fly
        lines = list(sitl.lines)
    rep = out.report or {}
    rtf = next((float(m.group(1)) for line in reversed(lines)
                if (m := re.search(r"real-time factor ([0-9.]+)", line))), math.nan)
    crashed = sum("crashed" in line for line in lines)
    assert sampler.lo is not None and sampler.hi is not None
    known = np.isfinite(sampler.lo) & np.isfinite(sampler.hi)
    lo, hi = sampler.lo[known], sampler.hi[known]
    spread_max = float(hi.max() - lo.min()) if known.any() else math.nan
    spread_min = max(0.0, float(lo.max() - hi.min())) if known.any() else math.nan
    mid = (lo + hi) / 2.0
    show_s = sampler.t_last - (sampler.t_show0 or 0.0)
    cpu_show = sampler.cpu_last - (sampler.cpu_show0 or sampler.cpu_last) - sampler.own_cpu_s
    onb = rep.get("onboard", {})
    res = {
        "vehicles": n, "show": "grid" if show_path is None else str(show_path), "networks": -(-n // 250),
        "speedup": speedup, "sitl_rss_peak_mb": round(sampler.rss_peak_mb), "control_hz": control_hz, "status_hz": status_hz,
        "sitl_start_wall_s": round(w_ready - w0, 1), "fly_wall_s": round(w_flown, 1),
        "upload_s": onb.get("upload_s"), "upload_bytes": onb.get("upload_bytes"),
        "upload_retries": onb.get("upload_retries"), "upload_resumes": onb.get("upload_resumes"),
        "start_brackets": int(known.sum()),
        "start_spread_s_bounds": [round(spread_min, 3), round(spread_max, 3)],
        "start_spread_mid_s": round(float(mid.max() - mid.min()), 3) if known.any() else None,
        "start_bracket_width_s_max": round(float((hi - lo).max()), 3) if known.any() else None,
        "gcs_cpu_s_total": round(cpu_fly, 2),
        "gcs_cpu_s_show": round(cpu_show, 2), "show_s_monitored": round(show_s, 2),
        "show_wall_s": round(sampler.wall_last - (sampler.wall_show0 or sampler.wall_last), 2),
        "gcs_cpu_per_vehicle_per_show_s": cpu_show / n / show_s if show_s > 0 else None,
        "gcs_cpu_per_vehicle_per_show_s_total": cpu_fly / n / max(show_s, 1e-9),
        "ticks": sampler.ticks, "bench_sampler_cpu_s": round(sampler.own_cpu_s, 3),
        "sitl_rtf": rtf, "landed": rep.get("landed"), "flown": rep.get("flown"),
        "closest_pair_m": (rep.get("closest_pair") or {}).get("distance_m"),
        "closest_pair": rep.get("closest_pair"),
        "sitl_crashes": crashed,
        "missed_start": onb.get("missed_start"), "flew_unheard": onb.get("flew_unheard"),
    }
    if prof and profile:
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(45)
        s.write("\n--- by own time ---\n")
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(30)
        profile.write_text(s.getvalue())
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="100,300", help="comma-separated fleet sizes of the synthetic grid show "
                   "(more than 250: several MAVLink networks of 250)")
    p.add_argument("--show", type=Path, action="append", default=[],
                   help="also fly this planned show file (its drone count is the size); repeatable")
    p.add_argument("--speedup", default="1", help="simulated seconds per wall second asked of the fleet: one value, "
                   "or one per run (sizes, then shows), comma-separated")
    p.add_argument("--control-hz", type=float, default=50.0, choices=(25.0, 50.0, 100.0))
    p.add_argument("--status-hz", type=float, default=2.0, help="DATA16 show status rate asked of each vehicle")
    p.add_argument("--profile", type=Path, help="cProfile the ground station (of the last size) into this text file")
    p.add_argument("--json", type=Path, help="write the results here too")
    p.add_argument("--reports", type=Path, help="keep each run's flight report (onboard-N.json + PNG) in this folder")
    args = p.parse_args(argv)
    runs: list[tuple[int, Path | None]] = [(int(s), None) for s in args.sizes.split(",") if s.strip()]
    runs += [(read_show(s).drone_count, s) for s in args.show]
    speedups = [float(x) for x in args.speedup.split(",") if x.strip()]
    if len(speedups) not in (1, len(runs)):
        print(f"onboard_scale: --speedup: give one value or {len(runs)}", file=sys.stderr)
        return 2
    speedups = speedups * len(runs) if len(speedups) == 1 else speedups
    results = []
    for k, (n, show_path) in enumerate(runs):
        r = run_size(n, speedups[k], args.control_hz, args.status_hz,
                     args.profile if k == len(runs) - 1 else None, show_path, args.reports)
        results.append(r)
        print(json.dumps(r), flush=True)
    print("| vehicles (networks), show | upload (fleet) | start spread (bounds) | GCS CPU / vehicle / show s | "
          "GCS core share (monitoring) | SITL RTF (asked) | landed, flown | closest pair | crashes | SITL memory | wall |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        per = r["gcs_cpu_per_vehicle_per_show_s"]
        share = r["gcs_cpu_s_show"] / r["show_wall_s"] if r["show_wall_s"] else math.nan
        lo, hi = r["start_spread_s_bounds"]
        show = "grid" if r["show"] == "grid" else Path(r["show"]).name
        print(f"| {r['vehicles']} ({r['networks']}), {show} | {r['upload_s']} s ({r['upload_bytes']} B) | "
              f"{lo:.2f}..{hi:.2f} s | {per * 1e3:.3f} ms | ~{share:.2f} | {r['sitl_rtf']:.2f} ({r['speedup']:g}) | "
              f"{r['landed']}, {r['flown']} | {r['closest_pair_m']} m | {r['sitl_crashes']} | "
              f"{r['sitl_rss_peak_mb'] / 1024:.1f} GB | {r['sitl_start_wall_s'] + r['fly_wall_s']:.0f} s |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
