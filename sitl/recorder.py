"""Rerun recording of the fleet's true state and light colours (never takes the fleet down)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

STATE_NAMES = ["east_m", "north_m", "up_m", "v_east_m_s", "v_north_m_s", "v_up_m_s", "roll_deg", "pitch_deg",
               "yaw_deg"]


class RerunRecorder:
    """Writes ``sitl/drones`` (Points3D, light colours) and per-vehicle true position to an .rrd file.

    Entity paths: ``sitl/drones`` all vehicles as coloured points (ENU metres, fleet frame), and per
    vehicle ``sitl/vehicles/<sysid>/state`` (9 scalar series: east/north/up m, v_east/v_north/v_up m/s,
    roll/pitch/yaw deg) and ``sitl/vehicles/<sysid>/led_rgb``, on the ``sim_time`` timeline.
    A logging failure warns once and recording stops; the fleet flies on.
    """

    def __init__(self, path: str | Path, strict: bool = False) -> None:
        import rerun as rr

        self.rr = rr
        self.strict = strict
        self.failed = False
        self.path = Path(path)
        self.rec = rr.RecordingStream("clipswarm_sitl")
        self.rec.save(str(self.path))
        self.rec.log("sitl/ground", rr.Boxes3D(half_sizes=[[50.0, 50.0, 0.01]], colors=[[60, 60, 60]]), static=True)
        self._named: set[int] = set()

    def log(self, t_s: float, rows: list[tuple]) -> None:
        """Log one snapshot: rows as ``World.snapshot`` makes them."""
        if self.failed or not rows:
            return
        try:
            rr, rec = self.rr, self.rec
            rec.set_time("sim_time", duration=t_s)
            rows = sorted(rows)
            pos = np.array([r[1] for r in rows], dtype=np.float32)
            rgb = np.array([r[2] for r in rows], dtype=np.uint8)
            # an unlit (black) light is drawn grey so the drone stays visible
            shown = np.where(rgb.sum(axis=1, keepdims=True) == 0, np.uint8(90), rgb)
            rec.log("sitl/drones", rr.Points3D(pos, colors=shown, radii=0.25, labels=[str(r[0]) for r in rows]))
            for r in rows:
                base = f"sitl/vehicles/{r[0]}"
                if r[0] not in self._named:
                    self._named.add(r[0])
                    rec.log(f"{base}/state", rr.SeriesLines(names=STATE_NAMES), static=True)
                    rec.log(f"{base}/led_rgb", rr.SeriesLines(names=["r", "g", "b"],
                                                              colors=[[255, 0, 0], [0, 200, 0], [0, 0, 255]]),
                            static=True)
                rec.log(f"{base}/state", rr.Scalars(np.array([*r[1], *r[6], *r[7]], dtype=np.float64)))
                rec.log(f"{base}/led_rgb", rr.Scalars(np.asarray(r[2], dtype=np.float64)))
        except Exception as exc:  # noqa: BLE001 - logging must never take a show down
            if self.strict:
                raise
            self.failed = True
            warnings.warn(f"Rerun logging failed, recording stopped: {exc}", RuntimeWarning, stacklevel=2)

    def close(self) -> None:
        """Flush and close the recording."""
        try:
            self.rec.flush()
            self.rec.disconnect()
        except Exception as exc:  # noqa: BLE001
            if self.strict:
                raise
            warnings.warn(f"Rerun flush failed: {exc}", RuntimeWarning, stacklevel=2)
