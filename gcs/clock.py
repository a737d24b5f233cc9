"""The show clock: show seconds from the wall clock (times a speed-up) or from the vehicles' clocks.

Flying real drones the wall clock is the truth. Rehearsing against a simulated fleet that may run
slower than asked (a busy CPU), the show follows the vehicles' own clock (the ``time_boot_ms`` of their
LOCAL_POSITION_NED, median over the fleet) so setpoints never run ahead of the simulation.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from gcs.links import Fleet

CLOCKS = ("wall", "vehicle")


class ShowClock:
    """Call :meth:`start` with the show time to begin at; :meth:`now` is then the show time."""

    def __init__(self, fleet: Fleet, speedup: float = 1.0, source: str = "wall",
                 monotonic: Callable[[], float] = time.monotonic, extrapolate_s: float = 0.2,
                 fresh_wall_s: float = 1.0) -> None:
        """``extrapolate_s``: a vehicle's clock is advanced by at most this much (its seconds) since its
        last position; ``fresh_wall_s``: only vehicles heard this recently (wall) count. Both should
        cover one telemetry period (10 Hz by default; onboard mode asks 1-2 Hz)."""
        if source not in CLOCKS:
            raise ValueError(f"clock must be one of {CLOCKS}, got {source!r}")
        self.fleet, self.speedup, self.source, self._mono = fleet, speedup, source, monotonic
        self.extrapolate_s, self.fresh_wall_s = extrapolate_s, fresh_wall_s
        self._t0 = 0.0
        self._wall0 = 0.0
        self._veh0: float | None = None
        self._last = -np.inf
        self._offsets: np.ndarray | None = None
        self._last_vehicle_s: float | None = None

    def vehicle_time_s(self) -> float | None:
        """Median of the vehicles' clocks, each extrapolated by at most ``extrapolate_s`` since last heard."""
        now = self._mono()
        ts = [
            st.boot_time_s + min(self.speedup * (now - st.pos_wall_s), self.extrapolate_s)
            for st in (link.state for link in self.fleet.links)
            if st.boot_time_s is not None and now - st.pos_wall_s < self.fresh_wall_s
        ]
        return float(np.median(ts)) if ts else None

    def start(self, t0_s: float) -> None:
        """The show clock reads ``t0_s`` now."""
        self._t0, self._wall0 = t0_s, self._mono()
        self._veh0 = self.vehicle_time_s() if self.source == "vehicle" else None
        self._last = t0_s
        if self._veh0 is not None:
            # each vehicle's clock relative to the fleet's median (they may have booted at different times)
            self._offsets = np.array([
                (link.state.boot_time_s - self._veh0) if link.state.boot_time_s is not None else 0.0
                for link in self.fleet.links])

    def ages_s(self) -> np.ndarray:
        """Show seconds since each vehicle's last position report (inf: never heard).

        On the vehicle clock this is measured in the fleet's own time, so a simulation that stalls
        (a busy CPU) does not look like every link lost at once.
        """
        now = self._mono()
        states = [link.state for link in self.fleet.links]
        wall_age = np.array([(now - st.pos_wall_s) * self.speedup for st in states])
        if self._offsets is None:
            return wall_age
        v = self.vehicle_time_s()
        if v is None:
            # nobody heard: the fleet's time (and the show clock) stands still, and so do the ages; a
            # fleet that stays silent is the stall timeout's (not every link lost at once)
            v = self._last_vehicle_s
            if v is None:
                return wall_age
        self._last_vehicle_s = v
        own = np.array([st.boot_time_s if st.boot_time_s is not None else -np.inf for st in states])
        return np.maximum(v - (own - self._offsets), 0.0)

    def now(self) -> float:
        """Show seconds (never goes back)."""
        if self._veh0 is not None:
            v = self.vehicle_time_s()
            # no vehicle heard for a second: the simulation stalls (or every link is down), and so
            # does the show; never fall back to the wall clock, which would jump ahead
            t = self._last if v is None else self._t0 + (v - self._veh0)
        else:
            t = self._t0 + self.speedup * (self._mono() - self._wall0)
        self._last = max(self._last, t)
        return self._last
