"""The flight recording read back with Rerun's own reader: layout, entities, timelines, colours equal
to the LED_CONTROLs sent (unlit grey), system-id labels, tracking and closest-pair series, events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.flightdata import Event, FlightRecord, Role
from gcs.report import closest_pair, write_rerun
from shows.rerunkit import UNLIT_RGB
from tests.rrdread import read_rrd, rgba

from .showkit import line_show

NS = 1_000_000_000


def flown_record(show, lag_s: float = 0.3) -> FlightRecord:
    """A 10 Hz record of the show flown 0.2 m off its plan, LEDs sent lag_s late (as a real link would)."""
    sysids = [d.id + 1 for d in show.drones]
    rec = FlightRecord(sysids)
    t = np.arange(0.0, show.duration_s, 0.1)
    plan, _, _ = show.sample_positions(t)
    want = np.clip(show.sample_colours(np.maximum(t - lag_s, 0.0)), 0, 255).astype(int)
    last = {}
    for k, tk in enumerate(t):
        rec.t_s.append(float(tk))
        rec.wall_s.append(float(tk))
        rec.plan_enu_m.append(plan[:, k])
        rec.pos_enu_m.append(plan[:, k] + [0.2, 0.0, 0.0])
        flying = plan[:, k, 2] > 0.5
        rec.role.append(np.where(flying, int(Role.SHOW), int(Role.GROUND)).astype(np.int8))
        rec.lost.append(np.zeros(len(sysids), bool))
        for i in range(len(sysids)):
            c = tuple(int(v) for v in want[i, k])
            if tk >= 1.0 and last.get(i) != c:  # nothing sent in the first second: the vehicles are unlit
                rec.led_sent.append((float(tk), i, *c))
                last[i] = c
    rec.events.append(Event(8.0, 2, "link_lost", "no telemetry for 1.5 s"))
    rec.events.append(Event(11.0, 2, "link_regained", "telemetry back"))
    rec.final_armed, rec.final_role = [False] * len(sysids), [int(Role.DONE)] * len(sysids)
    return rec


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> tuple:
    show = line_show(3)
    rec = flown_record(show)
    path = tmp_path_factory.mktemp("flight") / "f.rrd"
    assert write_rerun(show, rec, path, strict=True) is True
    return show, rec, read_rrd(path)


def test_flight_layout(flight) -> None:
    _, _, r = flight
    assert {(v["class"], v["origin"]) for v in r.views} == {
        ("3D", "flight"), ("TimeSeries", "flight/tracking"), ("TimeSeries", "flight/separation"),
        ("TextLog", "flight/events")}
    assert r.time_panel_timeline == "show_time"
    assert any(e.endswith("/EyeControls3D") for e in r.blueprint_entities)


def test_flight_entities_and_timelines(flight) -> None:
    _, rec, r = flight
    assert {"/flight", "/flight/ground", "/flight/homes", "/flight/flown", "/flight/planned", "/flight/trails",
            "/flight/planned_paths", "/flight/events", "/flight/event_markers", "/flight/separation/closest_pair_m",
            "/flight/separation/events"} | {f"/flight/tracking/{s}" for s in rec.sysids} <= r.entities
    assert r.static_value("/flight", "ViewCoordinates:xyz") is not None
    for e in r.entities - {"/__properties", "/flight", "/flight/ground", "/flight/homes", "/flight/planned_paths"}:
        assert r.timelines(e) == {"show_time"}, e


def test_flown_drones_wear_the_colours_commanded(flight) -> None:
    _, rec, r = flight
    rows = r.rows("/flight/flown", "Points3D:colors", "show_time")
    assert len(rows) == len(rec.t_s)
    sent = sorted(rec.led_sent)
    switches = 0
    for t_ns, packed in rows:
        got = rgba(packed)
        for i in range(len(rec.sysids)):
            mine = [c for t, j, *c in sent if j == i and t <= t_ns / NS + 1e-9]
            want = tuple(mine[-1]) if mine else (0, 0, 0)
            if max(want) == 0:
                assert tuple(got[i]) == UNLIT_RGB  # unlit: grey, never black nor (40, 40, 40)
            else:
                assert tuple(got[i]) == want, (t_ns, i)  # exact: no channel lift
        switches += 1
    assert switches > 100
    # the colours follow the commands, not the plan: 0.3 s after the 5 s blue -> red switch, still blue
    at = dict(rows)
    assert tuple(rgba(at[round(5.1 * NS)])[0]) == (0, 0, 255) and tuple(rgba(at[round(5.5 * NS)])[0]) == (255, 0, 0)
    assert r.rows("/flight/flown", "Points3D:labels", "show_time")[0][1] == ["1", "2", "3"]
    assert r.rows("/flight/flown", "Points3D:show_labels", "show_time")[0][1] == [True]


def test_tracking_and_closest_pair_series(flight) -> None:
    show, rec, r = flight
    err = r.rows("/flight/tracking/2", "Scalars:scalars", "show_time")
    assert len(err) > 100 and all(v == [pytest.approx(0.2)] for _, v in err)  # flown 0.2 m off, while in SHOW
    assert r.static_value("/flight/tracking/2", "SeriesLines:names") == ["sysid 2"]
    cp = r.rows("/flight/separation/closest_pair_m", "Scalars:scalars", "show_time")
    t = np.asarray(rec.t_s)
    from gcs.report import _arrays

    _, pos, _, role, _ = _arrays(rec)
    assert min(v[0] for _, v in cp) == pytest.approx(closest_pair(t, pos, role, show.safety.min_nav_altitude_m)["distance_m"],
                                                     abs=1e-3)


def test_events_as_log_lines_and_markers(flight) -> None:
    _, _, r = flight
    log = r.rows("/flight/events", "TextLog:text", "show_time")
    assert [(t, v[0]) for t, v in log] == [(8 * NS, "sysid 2: link_lost: no telemetry for 1.5 s"),
                                           (11 * NS, "sysid 2: link_regained: telemetry back")]
    assert r.rows("/flight/events", "TextLog:level", "show_time")[0][1] == ["WARN"]
    assert [t for t, _ in r.rows("/flight/separation/events", "Scalars:scalars", "show_time")] == [8 * NS, 11 * NS]
    markers = r.rows("/flight/event_markers", "Points3D:labels", "show_time")
    assert markers[0] == (8 * NS, ["2: link_lost"])
    assert [t for t, _ in r.rows("/flight/event_markers", "Clear:is_recursive", "show_time")] == [11 * NS, 14 * NS]


def test_a_failing_recording_warns_and_returns_false(tmp_path: Path) -> None:
    show = line_show(2)
    with pytest.warns(RuntimeWarning, match="Rerun recording"):
        assert write_rerun(show, flown_record(show), tmp_path / "no-such-dir" / "f.rrd") is False
