"""Online ORCA 3D (``rvo23d``) correction of show setpoints from live telemetry.

Every vehicle that is flown by the show (``cooperative``) gets a preferred velocity: the planned
velocity plus a proportional pull back onto the planned position. Vehicles that are not
commanded (lost link, landing on their own, landed in the air space of others) take part as agents
whose velocity is their last known velocity; their radius grows with the age of what we know, so a
silent vehicle is avoided with a margin. ORCA (reciprocal for the cooperative ones) returns a
collision-free velocity; when it differs from the preferred one the setpoint is corrected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shows.flags import bounded, validate

#: agents that take no part are parked far below the ground, well apart (metres)
_PARK_DEPTH_M = -1.0e5
_PARK_SPACING_M = 1.0e3


@dataclass(frozen=True)
class OrcaConfig:
    """Online avoidance settings."""

    radius_m: float = bounded(1.0, gt=0, le=50, unit="m")
    """Radius of the sphere each vehicle protects (centre distance 2 r is a near miss)."""
    radius_pad: float = bounded(1.25, ge=1, le=10, unit="x")
    """ORCA works with radius_m x radius_pad (a padded radius removes ORCA's small overlaps)."""
    neighbor_dist_m: float = bounded(12.0, gt=0, le=1000, unit="m")
    """Only vehicles this close are considered."""
    max_neighbors: int = bounded(10, ge=1, le=1000)
    """At most this many neighbours per vehicle."""
    time_horizon_s: float = bounded(2.0, gt=0, le=60, unit="s")
    """ORCA looks this far ahead for conflicts."""
    max_speed_m_s: float = bounded(10.0, gt=0, le=50, unit="m/s")
    """Speed limit of the corrected velocity."""
    position_gain_1_s: float = bounded(1.0, ge=0, le=10, unit="1/s")
    """Preferred velocity = planned velocity + gain x (planned - live position)."""
    obstacle_growth_m_s: float = bounded(0.5, ge=0, le=50, unit="m/s")
    """A non-cooperative vehicle's radius grows by this much per second since it was last heard."""
    obstacle_max_growth_m: float = bounded(5.0, ge=0, le=100, unit="m")
    """... by at most this much."""
    deviation_m_s: float = bounded(0.05, ge=0, le=10, unit="m/s")
    """A velocity change smaller than this is no correction (the plain setpoint is sent)."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Correction:
    """ORCA's answer for one step: velocity (N, 3) m/s, ENU; ``corrected`` (N,) where it changed."""

    vel_enu_m_s: np.ndarray
    pref_vel_enu_m_s: np.ndarray
    corrected: np.ndarray


class OrcaCorrector:
    """One rvo23d simulator with a slot per vehicle, reused every step."""

    def __init__(self, n: int, dt_s: float, config: OrcaConfig | None = None) -> None:
        import rvo23d

        self.cfg = cfg = config or OrcaConfig()
        self.n = n
        r = cfg.radius_m * cfg.radius_pad
        self.sim = rvo23d.PyRVOSimulator(dt_s, cfg.neighbor_dist_m, cfg.max_neighbors, cfg.time_horizon_s,
                                         r, cfg.max_speed_m_s)
        for i in range(n):
            self.sim.addAgent(self._park(i))

    @staticmethod
    def _park(i: int) -> tuple[float, float, float]:
        return (i * _PARK_SPACING_M, 0.0, _PARK_DEPTH_M)

    def step(self, live_pos_m: np.ndarray, live_vel_m_s: np.ndarray, plan_pos_m: np.ndarray,
             plan_vel_m_s: np.ndarray, cooperative: np.ndarray, obstacle: np.ndarray,
             age_s: np.ndarray | None = None) -> Correction:
        """One ORCA step.

        live_pos_m, live_vel_m_s, plan_pos_m, plan_vel_m_s: (N, 3) show ENU; cooperative (N,) bool:
        vehicles we command; obstacle (N,) bool: vehicles others must avoid but we do not command;
        age_s (N,): seconds since each vehicle's state was last heard (grows obstacle radii).
        """
        cfg = self.cfg
        n = self.n
        pref = np.zeros((n, 3))
        pref[cooperative] = plan_vel_m_s[cooperative] + cfg.position_gain_1_s * (
            plan_pos_m[cooperative] - live_pos_m[cooperative])
        speed = np.linalg.norm(pref, axis=1)
        over = speed > cfg.max_speed_m_s
        pref[over] *= (cfg.max_speed_m_s / speed[over])[:, None]
        pref[obstacle] = live_vel_m_s[obstacle]
        if not cooperative.any():
            # nobody to steer (onboard mode: no vehicle aborting): what the step would answer, without it
            return Correction(pref, pref.copy(), np.zeros(n, dtype=bool))
        age = np.zeros(n) if age_s is None else np.asarray(age_s, dtype=np.float64)
        r0 = cfg.radius_m * cfg.radius_pad
        sim = self.sim
        active = cooperative | obstacle
        for i in range(n):
            if active[i]:
                sim.setAgentPosition(i, tuple(live_pos_m[i]))
                sim.setAgentVelocity(i, tuple(live_vel_m_s[i]))
                sim.setAgentPrefVelocity(i, tuple(pref[i]))
                grow = min(cfg.obstacle_growth_m_s * age[i], cfg.obstacle_max_growth_m) if obstacle[i] else 0.0
                sim.setAgentRadius(i, r0 + grow)
            else:
                sim.setAgentPosition(i, self._park(i))
                sim.setAgentVelocity(i, (0.0, 0.0, 0.0))
                sim.setAgentPrefVelocity(i, (0.0, 0.0, 0.0))
        sim.doStep()
        vel = pref.copy()
        for k in np.flatnonzero(cooperative):
            vel[k] = sim.getAgentVelocity(int(k))
        corrected = cooperative & (np.linalg.norm(vel - pref, axis=1) > cfg.deviation_m_s)
        return Correction(vel, pref, corrected)
