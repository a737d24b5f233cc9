"""One flight from end to end: links, pre-flight, flight, report files. Used by ``fly`` and ``rehearse``."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import ConfigError, ParamRejected, PreflightFailed
from gcs.flight import Flight
from gcs.flightdata import Event, FlightConfig
from gcs.links import Fleet, LinkConfig
from gcs.onboard import OnboardFlight
from gcs.preflight import PreflightConfig, PreflightReport, run_preflight
from gcs.report import build_report, write_png, write_report, write_rerun
from shows.model import Show


@dataclass
class Outputs:
    """Where the report goes: JSON (PNG beside it, same stem) and an optional Rerun recording."""

    report_json: Path | None = None
    rerun_rrd: Path | None = None


@dataclass
class Outcome:
    """What happened: the pre-flight report, the flight report dict (None when refused)."""

    preflight: PreflightReport
    report: dict | None


def show_files(show: Show) -> list[bytes]:
    """Every drone's ``.skyb`` (onboard mode); ConfigError when the show cannot be written as one."""
    from shows.errors import ShowError
    from shows.skyb import encode_drone

    try:
        return [encode_drone(show, i) for i in range(show.drone_count)]
    except ShowError as exc:
        raise ConfigError(f"onboard: the show cannot be flown onboard: {exc}") from exc


def png_path(report_json: Path) -> Path:
    """The PNG written beside a report JSON."""
    return report_json.with_suffix(".png")


def refused_path(report_json: Path) -> Path:
    """Where a refused flight's report goes (``<stem>.refused.json``), so an earlier flight's report stays."""
    return report_json.with_name(report_json.stem + ".refused.json")


def _networks(fleet: Fleet) -> dict | None:
    """How a fleet of several MAVLink networks numbers its vehicles (None: one network, where the report's
    ``sysid`` is each vehicle's system id)."""
    if fleet.networks <= 1:
        return None
    size = fleet.cfg.network_size
    return {"count": fleet.networks, "size": size,
            "rule": f"the report's sysid k is vehicle k of the fleet: network (k - 1) // {size}, "
                    f"MAVLink system id (k - 1) % {size} + 1",
            "vehicles": [[link.sysid, link.network, link.mav_sysid] for link in fleet.links]}


def fly_show(show: Show, addresses: list[tuple[str, int]], signing_key: bytes | None,
             flight_cfg: FlightConfig, preflight_cfg: PreflightConfig, link_cfg: LinkConfig,
             outputs: Outputs, origin_lat_lon_deg: tuple[float, float] | None = None,
             on_flight: Callable[[Flight], None] | None = None,
             on_preflight: Callable[[PreflightReport], None] | None = None,
             on_progress: Callable[[dict], None] | None = None,
             on_event: Callable[[Event], None] | None = None,
             on_tick: Callable[[float], None] | None = None,
             extra: dict | None = None, params: list[tuple[str, float]] | None = None) -> Outcome:
    """Connect, set ``params`` (PARAM_SET, checked), check, fly (``flight_cfg.mode``: streamed, or
    onboard, ``flight_cfg.onboard``), report.

    Raises PreflightFailed (report attached) when refused, ParamRejected when a vehicle does not take a
    parameter (it keeps its old value, or never answers).
    """
    if flight_cfg.speedup > 1.0:
        # a sped-up fleet's own timers (DISARM_DELAY, setpoint timeouts) run faster: so must our retries
        # (but not below 0.2 s of wall time: a busy CPU answers late, and every retry costs a datagram)
        ack = max(link_cfg.ack_timeout_s / flight_cfg.speedup, min(link_cfg.ack_timeout_s, 0.2))
        # ... and our heartbeats: the vehicles' GCS failsafe (FS_GCS_TIMEOUT) counts on their clock
        beat = max(link_cfg.heartbeat_period_s / flight_cfg.speedup, 0.05)
        link_cfg = dataclasses.replace(link_cfg, ack_timeout_s=ack, heartbeat_period_s=beat)
    with Fleet(addresses, signing_key, link_cfg) as fleet:
        networks = _networks(fleet)
        for name, value in params or []:
            failed = fleet.set_param(name, value)
            if failed:
                more = f" (and {len(failed) - 1} more vehicle(s))" if len(failed) > 1 else ""
                raise ParamRejected(failed[0], name, value, fleet.param_refusal(failed[0], name) + more)
        onboard = flight_cfg.mode == "onboard"
        payloads = show_files(show) if onboard else []
        pre = run_preflight(fleet, show, preflight_cfg, origin_lat_lon_deg,
                            fixed=tuple(name for name, _ in params or []), onboard=onboard,
                            speedup=flight_cfg.speedup)
        if on_preflight is not None:
            on_preflight(pre)
        if not pre.ok or pre.frame is None:
            if outputs.report_json is not None:
                write_report({"show": show.title, "landed": False, "refused": pre.summary(),
                              "preflight": pre.to_dict(), "events": []}, refused_path(outputs.report_json))
            raise PreflightFailed(pre, pre.summary())
        flight = (OnboardFlight(fleet, show, pre.frame, flight_cfg, payloads, on_progress=on_progress,
                                on_event=on_event) if onboard else
                  Flight(fleet, show, pre.frame, flight_cfg, on_progress=on_progress, on_event=on_event))
        flight.on_tick = on_tick
        flight.record.events.extend(Event(0.0, sysid, kind, text) for sysid, kind, text in pre.events)
        if on_flight is not None:
            on_flight(flight)
        try:
            record = flight.run()
        finally:
            if on_flight is not None:
                on_flight(None)  # type: ignore[arg-type]
    report = build_report(show, record, flight_cfg.speedup,
                          {"preflight": {"origin": pre.origin, "ok": pre.ok, "warnings": pre.warnings,
                                         "events": len(pre.events)},
                           "params_set": dict(params or []), "mode": flight_cfg.mode,
                           **({"onboard": flight.report_extra()} if isinstance(flight, OnboardFlight) else {}),
                           **({"networks": networks} if networks else {}),
                           **(extra or {})})
    if outputs.report_json is not None:
        write_report(report, outputs.report_json)
        write_png(show, record, report, png_path(outputs.report_json))
    if outputs.rerun_rrd is not None:
        write_rerun(show, record, outputs.rerun_rrd)
    return Outcome(pre, report)
