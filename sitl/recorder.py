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
        self._named: set[int] = set()
        self._blueprint_sent = False

    def log(self, t_s: float, rows: list[tuple]) -> None:
        """Log one snapshot: rows as ``World.snapshot`` makes them."""
        if self.failed or not rows:
            return
        try:
            rr, rec = self.rr, self.rec
            rec.set_time("sim_time", duration=t_s)
            rows = sorted(rows)
            if not self._blueprint_sent:
                self._send_blueprint(rows[0][0])
                self._log_ground(np.array([r[1] for r in rows], dtype=np.float64))
            pos = np.array([r[1] for r in rows], dtype=np.float32)
            rgb = np.array([r[2] for r in rows], dtype=np.uint8)
            # an unlit (black) light is drawn grey so the drone stays visible
            shown = np.where(rgb.sum(axis=1, keepdims=True) == 0, np.uint8(90), rgb)
            rec.log("sitl/drones", rr.Points3D(pos, colors=shown, radii=0.4, labels=[str(r[0]) for r in rows]))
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

    def _log_ground(self, pos: np.ndarray) -> None:
        """A ground plate under the fleet's homes (10 m margin), just below z = 0."""
        lo, hi = pos[:, :2].min(axis=0) - 10.0, pos[:, :2].max(axis=0) + 10.0
        centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, -0.06]
        half = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, 0.05]
        self.rec.log("sitl/ground", self.rr.Boxes3D(centers=[centre], half_sizes=[half], colors=[[70, 70, 70]],
                                                    fill_mode="solid"), static=True)

    def _send_blueprint(self, first_sysid: int) -> None:
        """Layout: the fleet in 3D (large), and the first vehicle's true state and light over time."""
        import rerun.blueprint as rrb

        self._blueprint_sent = True
        vehicle = f"sitl/vehicles/{first_sysid}"
        self.rec.send_blueprint(rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(name="fleet (true positions, light colours)", origin="sitl",
                                  contents=["sitl/drones", "sitl/ground"]),
                rrb.Vertical(
                    rrb.TimeSeriesView(name=f"vehicle {first_sysid}: true state", origin=f"{vehicle}/state"),
                    rrb.TimeSeriesView(name=f"vehicle {first_sysid}: light", origin=f"{vehicle}/led_rgb"),
                ),
                column_shares=[3, 2],
            ),
            collapse_panels=True,
        ))

    def close(self) -> None:
        """Flush and close the recording."""
        try:
            self.rec.flush()
            self.rec.disconnect()
        except Exception as exc:  # noqa: BLE001
            if self.strict:
                raise
            warnings.warn(f"Rerun flush failed: {exc}", RuntimeWarning, stacklevel=2)
