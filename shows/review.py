"""Rerun logging of a show, in a layout a person reads at a glance.

Layout (:func:`review_blueprint`): a large 3D view from the audience's side (``show``: ground, home
grid, audience, drones in their light colours with system-id labels on hover, short trails); beside
it the formation that is on at the current show time (``formation``, its own 2D space, cleared
between formations), the show's timeline of formations (``timeline``) and the safety series over
show time (``safety/separation``: closest pair against the minimum distance; ``safety/speed``: the
fastest drone's horizontal and vertical speed against the envelope). Everything is on ``show_time``.

A logging failure warns once and never raises (``strict=True`` in tests raises instead).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SettingError
from .flags import bounded, validate
from .model import Formation, Show
from .rerunkit import audience_eye, display_colours, log_scene

TIMELINE = "show_time"
#: Most frames one recording logs (duration / dt_s); beyond it dt_s is refused as too small for the show.
MAX_FRAMES = 200_000
#: Drones beyond this get no labels (labels cost memory in the viewer).
MAX_LABELLED = 250


@dataclass(frozen=True)
class ReviewConfig:
    """What a review recording logs."""

    dt_s: float = bounded(0.2, ge=0.01, le=60, unit="s")
    """Seconds of show time between logged frames."""
    trail_s: float = bounded(3.0, ge=0, le=60, unit="s")
    """Length of each drone's trail (no trails above 300 drones)."""

    def __post_init__(self) -> None:
        validate(self)

    def check_frames(self, show: Show) -> None:
        """SettingError (dt_s) when this step would log more than MAX_FRAMES frames of the show."""
        if show.duration_s / self.dt_s > MAX_FRAMES:
            raise SettingError("dt_s", f"{self.dt_s:g} s is too fine for a {show.duration_s:g} s show "
                               f"(more than {MAX_FRAMES} frames)")


def contour_image(formation: Formation, size_px: int = 160, outline: bool = True) -> np.ndarray:
    """(size, size, 3) uint8: the formation's contour drawn in its colour on black, drones as dots
    (``outline=False``: the dots only, for a filled formation whose points are not one contour)."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (size_px, size_px), (0, 0, 0))
    draw = ImageDraw.Draw(img)
    pts = [(float(x) * (size_px - 1), (1 - float(y)) * (size_px - 1)) for x, y in formation.contour]
    rgb = tuple(int(c) for c in formation.colour_rgb)
    if outline and len(pts) >= 3:
        draw.polygon(pts, outline=rgb)
    r = max(1.5, size_px / 100) if len(pts) <= 200 else 1.0
    for x, y in pts:
        draw.ellipse([x - r, y - r, x + r, y + r], fill=rgb)
    return np.asarray(img)


def sysid_labels(show: Show) -> list[str] | None:
    """Each drone's MAVLink system id (drone id + 1, as the ground station flies it) as its label."""
    return [str(d.id + 1) for d in show.drones] if show.drone_count <= MAX_LABELLED else None


def closest_pair_series(pos_m: np.ndarray, min_nav_alt_m: float) -> np.ndarray:
    """(T,) closest pair per frame, as the show checker counts it (pairs with both drones below
    min_nav_alt_m exempt): the smallest nearest-neighbour distance of any drone above it; NaN
    where fewer than two drones fly. ``pos_m``: (N, T, 3)."""
    from scipy.spatial import cKDTree

    out = np.full(pos_m.shape[1], np.nan)
    if pos_m.shape[0] < 2:
        return out
    for k in range(pos_m.shape[1]):
        p = pos_m[:, k]
        high = p[:, 2] >= min_nav_alt_m
        if not high.any():
            continue
        d, _ = cKDTree(p).query(p[high], k=2)
        out[k] = float(d[:, 1].min())
    return out


def review_blueprint(show: Show, extra: Sequence[Any] = ()) -> Any:
    """The review layout (see the module docstring); ``extra`` containers become more tabs (plan's searches)."""
    import rerun.blueprint as rrb

    t = np.linspace(0.0, show.duration_s, 60)
    eye, target = audience_eye(show.sample_positions(t)[0], show.meta.get("audience_position_m"))
    main = rrb.Horizontal(
        rrb.Spatial3DView(name="show, from the audience", origin="show",
                          eye_controls=rrb.EyeControls3D(position=eye, look_target=target, eye_up=[0, 0, 1]),
                          line_grid=rrb.LineGrid3D(visible=False)),
        rrb.Vertical(
            rrb.Spatial2DView(name="formation on now", origin="formation"),
            rrb.TextLogView(name="timeline of formations", origin="timeline"),
            rrb.TimeSeriesView(name="closest pair (m)", origin="safety/separation"),
            rrb.TimeSeriesView(name="fastest drone (m/s)", origin="safety/speed"),
            row_shares=[3, 2, 2, 2],
        ),
        column_shares=[3, 2], name="show",
    )
    return rrb.Blueprint(rrb.Tabs(main, *extra) if extra else main,
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


class ShowRecorder:
    """Logs shows to a Rerun RecordingStream (``save`` to .rrd, or a viewer)."""

    def __init__(self, stream: Any, strict: bool = False) -> None:
        import rerun as rr

        self._rr, self._stream, self._strict, self._warned = rr, stream, strict, False

    @classmethod
    def to_file(cls, path: str, application_id: str = "clipswarm-review", strict: bool = False) -> ShowRecorder:
        """A recorder saving to an .rrd file."""
        import rerun as rr

        stream = rr.RecordingStream(application_id)
        stream.save(str(path))
        return cls(stream, strict)

    @classmethod
    def to_viewer(cls, url: str, application_id: str = "clipswarm-review", strict: bool = False) -> ShowRecorder:
        """A recorder streaming to a viewer listening on ``url`` (see :func:`shows.viewer.start_viewer`)."""
        import rerun as rr

        stream = rr.RecordingStream(application_id)
        stream.connect_grpc(url)
        return cls(stream, strict)

    @classmethod
    def unconnected(cls, application_id: str = "clipswarm-review", strict: bool = False) -> ShowRecorder:
        """A recorder with no sink yet (``--web`` serves it)."""
        import rerun as rr

        return cls(rr.RecordingStream(application_id), strict)

    @property
    def stream(self) -> Any:
        """The underlying RecordingStream."""
        return self._stream

    def _fail(self, exc: Exception) -> None:
        if self._strict:
            raise exc
        if not self._warned:
            warnings.warn(f"Rerun logging disabled: {exc}", RuntimeWarning, stacklevel=3)
            self._warned = True
        self._stream = None

    def call(self, fn: Any) -> None:
        """Run ``fn(rr, stream)`` failure-safe (warn once, then stop logging; strict: raise)."""
        if self._stream is None:
            return
        try:
            fn(self._rr, self._stream)
        except Exception as exc:  # noqa: BLE001 - logging must never take a show down
            self._fail(exc)

    def log_at(self, entity: str, timeline: str, sequence: int, item_factory: Any, static: bool = False) -> None:
        """Log ``item_factory(rr)`` at ``entity`` at ``sequence`` on a sequence timeline (failure-safe).
        The timeline is reset afterwards, so it never leaks onto later rows (a plan's show rows)."""
        def log(rr: Any, rec: Any) -> None:
            rec.set_time(timeline, sequence=sequence)
            try:
                rec.log(entity, item_factory(rr), static=static)
            finally:
                rec.reset_time()

        self.call(log)

    def send_blueprint(self, blueprint: Any) -> None:
        """Send the layout (failure-safe)."""
        self.call(lambda rr, rec: rec.send_blueprint(blueprint))

    def log_show(self, show: Show, dt_s: float = 0.2, trail_s: float = 3.0, max_trail_drones: int = 300,
                 extra_views: Sequence[Any] = (), blueprint: bool = True) -> None:
        """Log the whole show, one frame every dt_s (trails of trail_s only up to max_trail_drones drones,
        to keep big recordings small), and its layout (``extra_views``: more tabs, e.g. plan's searches)."""
        if show.drone_count > max_trail_drones:
            trail_s = 0.0

        def log(rr: Any, rec: Any) -> None:
            if blueprint:
                rec.send_blueprint(review_blueprint(show, extra_views))
            self._log_show(show, dt_s, trail_s)

        self.call(log)

    def _log_show(self, show: Show, dt_s: float, trail_s: float) -> None:
        rr, rec = self._rr, self._stream
        rec.reset_time()  # nothing logged before (a plan's search iterations) stamps the show's rows
        audience = show.meta.get("audience_position_m")
        audience = audience if isinstance(audience, list) and len(audience) == 3 else None
        log_scene(rr, rec, "show", np.array([d.home_m for d in show.drones]), audience)
        self._log_formations(show)
        t = np.arange(0.0, show.duration_s + dt_s, dt_s)
        pos, vel, _ = show.sample_positions(t)
        rgb = np.clip(show.sample_colours(t), 0, 255).astype(np.uint8)
        n_trail = max(2, int(round(trail_s / dt_s)))
        labels = sysid_labels(show)
        for k, tk in enumerate(t):
            rec.set_time(TIMELINE, duration=float(tk))
            colours = display_colours(rgb[:, k])
            rec.log("show/drones", rr.Points3D(pos[:, k], colors=colours, radii=0.6, labels=labels,
                                               show_labels=False))
            lo = max(0, k - n_trail)
            if trail_s > 0 and k - lo >= 1:
                rec.log("show/trails", rr.LineStrips3D(list(pos[:, lo : k + 1]), colors=colours, radii=0.08))
        rec.reset_time()
        self._log_safety(show, t, pos, vel)

    def _log_formations(self, show: Show) -> None:
        """Each formation's image and word in ``formation`` from its start, cleared at its end; its
        start and end (and the show's segments) as lines of the ``timeline/formations`` log."""
        rr, rec = self._rr, self._stream
        entries: list[tuple[float, str, str]] = []
        for name, span in (show.meta.get("segments_s") or {}).items():
            if isinstance(span, list) and len(span) == 2:
                entries.append((float(span[0]), "DEBUG", f"{name} begins"))
        raw = show.meta.get("fill")
        fills: list = raw if isinstance(raw, list) else []
        for k, f in enumerate(show.formations):
            rec.set_time(TIMELINE, duration=f.t_start_s)
            solid = k < len(fills) and isinstance(fills[k], dict) and fills[k].get("fill") == "solid"
            img = contour_image(f, size_px=320 if solid else 160, outline=not solid)
            rec.log("formation/image", rr.Image(img))
            rec.log("formation/word", rr.Points2D([[6, 10]], radii=0.1, colors=[(255, 255, 255)],
                                                  labels=[f"{f.word}: {f.prompt}"], show_labels=True))
            rec.set_time(TIMELINE, duration=f.t_end_s)
            rec.log("formation", rr.Clear(recursive=True))
            entries.append((f.t_start_s, "INFO", f"{f.word} on: {f.prompt} (score {f.score:.4f}, {f.scorer})"))
            entries.append((f.t_end_s, "DEBUG", f"{f.word} off"))
        for t_s, level, text in sorted(entries):
            rec.set_time(TIMELINE, duration=t_s)
            rec.log("timeline/formations", rr.TextLog(text, level=level))
        rec.reset_time()

    def _log_safety(self, show: Show, t: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
        """Closest pair and the fastest drone's speeds over show time, each against its limit."""
        rr, rec = self._rr, self._stream
        s = show.safety
        closest = closest_pair_series(pos, s.min_nav_altitude_m)
        v_xy = np.linalg.norm(vel[:, :, :2], axis=2).max(axis=0) if len(pos) else np.zeros(len(t))
        v_z = np.abs(vel[:, :, 2]).max(axis=0) if len(pos) else np.zeros(len(t))
        series = {
            "safety/separation/closest_pair_m": (closest, "closest pair", (255, 200, 0)),
            "safety/separation/min_distance_m": (np.full(len(t), s.min_distance_m), "minimum distance", (255, 60, 60)),
            "safety/speed/horizontal_m_s": (v_xy, "horizontal", (80, 180, 255)),
            "safety/speed/vertical_m_s": (v_z, "vertical", (120, 255, 120)),
            "safety/speed/horizontal_limit_m_s": (np.full(len(t), s.max_speed_xy_m_s), "horizontal limit", (40, 90, 160)),
            "safety/speed/vertical_limit_m_s": (np.full(len(t), s.max_speed_z_m_s), "vertical limit", (60, 140, 60)),
        }
        for entity, (values, name, colour) in series.items():
            rec.log(entity, rr.SeriesLines(names=[name], colors=[colour]), static=True)
            ok = np.isfinite(values)
            rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t[ok])],
                             columns=rr.Scalars.columns(scalars=values[ok]))

    @property
    def failed(self) -> bool:
        """True once logging has failed (and was disabled): the recording is incomplete."""
        return self._warned

    def close(self, timeout_s: float = 30.0) -> None:
        """Flush the recording (raises, or warns once, when it has not gone out within timeout_s)."""
        self.call(lambda rr, rec: rec.flush(timeout_sec=timeout_s))

    def finish(self, timeout_s: float = 30.0) -> None:
        """Flush and end the recording (a file sink is complete on disk after this)."""
        self.close(timeout_s)
        self.call(lambda rr, rec: rec.disconnect())
