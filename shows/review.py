"""Rerun logging of a show: drones as coloured points on the ``show_time`` timeline, short trails,
the ground grid, the audience, and an image of each formation's contour in its colour.

A logging failure warns once and never raises (``strict=True`` in tests raises instead).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import SettingError
from .flags import bounded, validate
from .model import Formation, Show

TIMELINE = "show_time"
#: Most frames one recording logs (duration / dt_s); beyond it dt_s is refused as too small for the show.
MAX_FRAMES = 200_000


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


def contour_image(formation: Formation, size_px: int = 160) -> np.ndarray:
    """(size, size, 3) uint8: the formation's contour drawn in its colour on black, drones as dots."""
    from PIL import Image, ImageDraw

    img = Image.new("RGB", (size_px, size_px), (0, 0, 0))
    draw = ImageDraw.Draw(img)
    pts = [(float(x) * (size_px - 1), (1 - float(y)) * (size_px - 1)) for x, y in formation.contour]
    rgb = tuple(int(c) for c in formation.colour_rgb)
    if len(pts) >= 3:
        draw.polygon(pts, outline=rgb)
    r = max(1.5, size_px / 100)
    for x, y in pts:
        draw.ellipse([x - r, y - r, x + r, y + r], fill=rgb)
    return np.asarray(img)


class ShowRecorder:
    """Logs shows to a Rerun RecordingStream (``save`` to .rrd, or ``spawn`` a viewer)."""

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
    def spawn(cls, application_id: str = "clipswarm-review") -> ShowRecorder:
        """A recorder streaming to a freshly spawned Rerun viewer."""
        import rerun as rr

        stream = rr.RecordingStream(application_id)
        stream.spawn()
        return cls(stream)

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

    def log_at(self, entity: str, timeline: str, sequence: int, item_factory: Any) -> None:
        """Log ``item_factory(rr)`` at ``entity`` on a sequence timeline (failure-safe, like everything here)."""
        if self._stream is None:
            return
        try:
            self._stream.set_time(timeline, sequence=sequence)
            self._stream.log(entity, item_factory(self._rr))
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def log_show(self, show: Show, dt_s: float = 0.2, trail_s: float = 3.0, max_trail_drones: int = 300) -> None:
        """Log the whole show, one frame every dt_s (trails of trail_s only up to max_trail_drones drones,
        to keep big recordings small)."""
        if show.drone_count > max_trail_drones:
            trail_s = 0.0
        if self._stream is None:
            return
        try:
            self._log_show(show, dt_s, trail_s)
        except Exception as exc:  # noqa: BLE001 - logging must never take a show down
            self._fail(exc)

    def _log_show(self, show: Show, dt_s: float, trail_s: float) -> None:
        rr, rec = self._rr, self._stream
        rec.log("show", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        homes = np.array([d.home_m for d in show.drones])
        rec.log("show/grid", rr.Points3D(homes, colors=[(90, 90, 90)], radii=0.3), static=True)
        audience = show.meta.get("audience_position_m")
        if isinstance(audience, list) and len(audience) == 3:
            rec.log("show/audience", rr.Points3D([audience], colors=[(255, 255, 255)], radii=1.5,
                                                 labels=["audience"]), static=True)
        for f in show.formations:
            rec.set_time(TIMELINE, duration=f.t_start_s)
            rec.log(f"show/formations/{f.word}", rr.Image(contour_image(f)))
            rec.log("show/formation", rr.TextLog(f"{f.word}: {f.prompt} (score {f.score:.4f}, {f.scorer})"))
        t = np.arange(0.0, show.duration_s + dt_s, dt_s)
        pos, _, _ = show.sample_positions(t)
        rgb = np.clip(show.sample_colours(t), 0, 255).astype(np.uint8)
        n_trail = max(2, int(round(trail_s / dt_s)))
        ids = [str(d.id) for d in show.drones] if show.drone_count <= 100 else None  # labels are costly
        for k, tk in enumerate(t):
            rec.set_time(TIMELINE, duration=float(tk))
            colours = rgb[:, k]
            lit = np.maximum(colours, 40)  # a dark drone is still visible
            rec.log("show/drones", rr.Points3D(pos[:, k], colors=lit, radii=0.6, labels=ids))
            lo = max(0, k - n_trail)
            if trail_s > 0 and k - lo >= 1:
                rec.log("show/trails", rr.LineStrips3D(list(pos[:, lo : k + 1]), colors=lit, radii=0.08))

    @property
    def failed(self) -> bool:
        """True once logging has failed (and was disabled): the recording is incomplete."""
        return self._warned

    def close(self) -> None:
        """Flush the recording."""
        if self._stream is None:
            return
        try:
            self._stream.flush()
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def finish(self) -> None:
        """Flush and end the recording (a file sink is complete on disk after this)."""
        self.close()
        if self._stream is None:
            return
        try:
            self._stream.disconnect()
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)
