"""Compose formations into a show: ground grid, takeoff, assignment + transition + hold per formation,
light fades, landing back on the grid, and a final whole-show safety check."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from shows.model import Drone, Formation, LightProgram, Show, Trajectory
from shows.safety import CheckConfig, SafetyReport, check_show

from .config import TRANSITION_METHODS, ComposeConfig
from .errors import ComposeError, ComposeInputError
from .fill import Filled, check_frame, fill_for, place_solid
from .geometry import auto_size_m, ground_grid, place_formation, takeoff_slots
from .motion import Track, add_move, hold_all, move_knots
from .synthetic import resample_closed
from .transitions import apply_transition, plan_transition


@dataclass(frozen=True, eq=False)
class FormationInput:
    """One formation to show: its 2D points (M, 2, unit square, contour order) and provenance."""

    word: str
    points: np.ndarray
    colour: str = "white"
    colour_rgb: tuple[int, int, int] = (255, 255, 255)
    prompt: str = ""
    scorer: str = ""
    score: float = 0.0


@dataclass(frozen=True)
class TransitionStats:
    """One transition of the show: to which formation, how it was planned and flown."""

    to: str
    """The formation's word, or ``landing grid``."""
    method: str
    """How it was planned (see :data:`~planner.compose.config.TRANSITION_METHODS`)."""
    duration_s: float
    straight_conflicts: int
    """Pairs of drones that straight synchronised lines would have brought too close."""
    layers: int
    """Depth layers of the formation flown to."""
    path_m: float | None = None
    """Flown path length summed over the drones (only with ``path_stats``)."""
    straight_m: float | None = None
    """Straight-line path length summed over the drones (only with ``path_stats``)."""

    def to_meta(self) -> dict:
        """The show file's ``meta.transitions`` entry (without the path lengths)."""
        return {"to": self.to, "method": self.method, "duration_s": self.duration_s,
                "straight_conflicts": self.straight_conflicts, "layers": self.layers}


@dataclass(frozen=True, eq=False)
class ComposeResult:
    """The show, its safety report, per-stage seconds and per-transition statistics."""

    show: Show
    report: SafetyReport
    stage_s: dict[str, float]
    transitions: tuple[TransitionStats, ...] = field(default_factory=tuple)


def hungarian(starts: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """perm (N,) minimising sum |starts[i] - goals[perm[i]]|² (scipy's linear_sum_assignment)."""
    cost = ((starts[:, None, :] - goals[None, :, :]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(len(starts), dtype=int)
    perm[rows] = cols
    return perm


def _validate(formations: Sequence[FormationInput], n: int, cfg: ComposeConfig) -> None:
    if n < 1:
        raise ComposeInputError("need at least one drone")
    if not formations:
        raise ComposeInputError("need at least one formation")
    if cfg.transition not in TRANSITION_METHODS:
        raise ComposeInputError(f"unknown transition {cfg.transition!r}; choose from {', '.join(TRANSITION_METHODS)}")
    if cfg.hold_s <= 0:
        raise ComposeInputError("hold_s must be > 0")
    if cfg.grid_spacing_m < cfg.safety.min_distance_m:
        raise ComposeInputError(f"grid spacing {cfg.grid_spacing_m:g} m is below the min distance {cfg.safety.min_distance_m:g} m")
    if cfg.takeoff_altitude_m < cfg.safety.min_nav_altitude_m:
        raise ComposeInputError("takeoff altitude must be at least the min navigation altitude")
    searched_as_contour = cfg.fill == "contour" or (cfg.fill == "auto" and n <= cfg.fill_search_drones)
    for f in formations:
        shape = np.asarray(f.points).shape
        if searched_as_contour and shape != (n, 2):
            raise ComposeInputError(f"formation {f.word!r} has {shape} points; expected ({n}, 2)")
        if len(shape) != 2 or shape[1] != 2 or shape[0] < 3:
            raise ComposeInputError(f"formation {f.word!r} has {shape} points; expected (M >= 3, 2)")


def _place_all(formations: Sequence[FormationInput], n: int, cfg: ComposeConfig) -> tuple[list[Filled], float]:
    """Place every formation (contour or solid, see :func:`~planner.compose.fill.fill_for`); contours
    share one size (so consecutive points are a formation spacing apart in all of them). Returns the
    placements and the contours' size (the largest solid size where there is no contour)."""
    pts = [np.asarray(f.points, dtype=np.float64) for f in formations]
    kinds = [fill_for(p, n, cfg) for p in pts]
    contours = {k: (p if len(p) == n else resample_closed(p, n)) for k, p in enumerate(pts) if kinds[k] == "contour"}
    size_m = auto_size_m(list(contours.values()), cfg) if contours else 0.0
    placed: list[Filled] = []
    for k, f in enumerate(formations):
        if kinds[k] == "contour":
            goals, n_layers = place_formation(contours[k], size_m, cfg)
            step = float(np.linalg.norm(np.roll(contours[k], -1, axis=0) - contours[k], axis=1).mean()) * size_m
            placed.append(Filled(goals, contours[k], "contour", size_m, n_layers, step))
        else:
            placed.append(place_solid(pts[k], n, cfg))
        check_frame(placed[-1].goals_m, f.word, cfg)
    return placed, size_m or max(p.size_m for p in placed)


def _path_stats(starts: np.ndarray, goals: np.ndarray, tracks: list[Track], t0: float, t1: float) -> tuple[float, float]:
    straight = float(np.linalg.norm(goals - starts, axis=1).sum())
    flown = 0.0
    for tr in tracks:
        t = np.array(tr.t_s)
        sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        traj = Trajectory(t[sel], np.array(tr.pos_m)[sel], np.array(tr.vel_m_s)[sel])
        ts = np.linspace(t0, t1, 200)
        p, _, _ = traj.sample(ts)
        flown += float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return flown, straight


def _lights(times: list[tuple[float, tuple[int, int, int], bool]]) -> LightProgram:
    t = np.array([x[0] for x in times])
    for k in range(1, len(t)):  # a zero-length transition: keep the colour change, 20 ms later
        t[k] = max(t[k], t[k - 1] + 0.02)
    return LightProgram(t, np.array([x[1] for x in times]), np.array([x[2] for x in times]))


def _rgb(c: Sequence[int]) -> tuple[int, int, int]:
    return int(c[0]), int(c[1]), int(c[2])


def _transition(tracks: list[Track], pos: np.ndarray, goals: np.ndarray, t: float, cfg: ComposeConfig, to: str,
                layers: int, path_stats: bool, stage: dict[str, float]) -> tuple[float, np.ndarray, TransitionStats]:
    """Assign the drones at ``pos`` (N, 3) to ``goals`` (N, 3) (Hungarian), plan the transition and add it
    to ``tracks`` from time ``t``. Returns the arrival time, the assignment (goal of drone i:
    ``goals[perm[i]]``) and its statistics; the seconds spent go to ``stage``."""
    tic = time.perf_counter()
    perm = hungarian(pos, goals)
    stage["assignment_s"] += time.perf_counter() - tic
    tic = time.perf_counter()
    plan = plan_transition(pos, goals[perm], cfg)
    stage["transitions_s"] += time.perf_counter() - tic
    t_end = apply_transition(tracks, plan, t, pos, goals[perm])
    path, straight = _path_stats(pos, goals[perm], tracks, t, t_end) if path_stats else (None, None)
    return t_end, perm, TransitionStats(to, plan.method, t_end - t, plan.straight_conflicts, layers, path, straight)


def compose_show(formations: Sequence[FormationInput], n_drones: int, cfg: ComposeConfig | None = None,
                 title: str = "", meta: dict | None = None, check: CheckConfig | None = None,
                 path_stats: bool = False) -> ComposeResult:
    """Compose a show for n_drones through the formations; raises ComposeError if it cannot be made safe."""
    cfg = cfg or ComposeConfig()
    _validate(formations, n_drones, cfg)
    env = cfg.safety
    stage: dict[str, float] = {}
    tic = time.perf_counter()
    homes, parity = ground_grid(n_drones, cfg.grid_spacing_m)
    slots = takeoff_slots(homes, parity, cfg)
    placed, size_m = _place_all(formations, n_drones, cfg)
    stage["placement_s"] = time.perf_counter() - tic
    stage["assignment_s"] = stage["transitions_s"] = 0.0

    tracks = [Track() for _ in range(n_drones)]
    everyone = np.arange(n_drones)
    for i in everyone:
        tracks[i].add(0.0, homes[i], np.zeros(3))
    knots = move_knots(homes, slots, env, cfg.speed_margin, v_z=min(cfg.takeoff_speed_m_s, env.max_speed_z_m_s))
    t = add_move(tracks, everyone, 0.0, homes, slots, knots)
    takeoff_end = t
    idle = _rgb(cfg.idle_rgb)
    light_keys: list[tuple[float, tuple[int, int, int], bool]] = [(0.0, (0, 0, 0), False), (t, idle, True)]
    pos = slots.copy()
    shown: list[Formation] = []
    stats: list[TransitionStats] = []
    for f, fp in zip(formations, placed, strict=True):
        goals = fp.goals_m
        t, perm, rec = _transition(tracks, pos, goals, t, cfg, f.word, fp.layers, path_stats, stage)
        stats.append(rec)
        rgb = _rgb(f.colour_rgb)
        light_keys.append((t, rgb, True))
        arrive = t
        t += cfg.hold_s
        hold_all(tracks, t)
        light_keys.append((t, rgb, False))
        pos = goals[perm]
        shown.append(Formation(word=f.word, prompt=f.prompt, colour=f.colour, colour_rgb=rgb, scorer=f.scorer,
                               score=float(f.score), contour=fp.picture,
                               t_start_s=arrive, t_end_s=t))
    # landing: back over the grid (any free slot, Hungarian), then straight down
    landing_start = t
    t, perm, rec = _transition(tracks, pos, slots, t, cfg, "landing grid", 1, path_stats, stage)
    stats.append(rec)
    light_keys.append((t, idle, True))
    land_pos = homes[perm]
    knots = move_knots(slots[perm], land_pos, env, cfg.speed_margin,
                       v_z=min(cfg.landing_speed_m_s, env.max_speed_z_m_s))
    t = add_move(tracks, everyone, t, slots[perm], land_pos, knots)
    light_keys.append((t, (0, 0, 0), True))

    drones = tuple(
        Drone(id=int(i), home_m=(float(homes[i, 0]), float(homes[i, 1]), float(homes[i, 2])),
              trajectory=Trajectory(np.array(tracks[i].t_s), np.array(tracks[i].pos_m), np.array(tracks[i].vel_m_s)),
              lights=_lights(light_keys))
        for i in everyone
    )
    cfg_dict = asdict(cfg)
    cfg_dict["idle_rgb"] = list(cfg.idle_rgb)
    show_meta = dict(meta or {})
    show_meta.update({
        "compose": cfg_dict, "formation_size_m": size_m,
        "audience_position_m": [0.0, -cfg.audience_distance_m, 1.7],
        "segments_s": {"takeoff": [0.0, takeoff_end], "show": [takeoff_end, landing_start], "landing": [landing_start, t]},
        "transitions": [s.to_meta() for s in stats],
        "fill": [{"word": f.word, "fill": fp.fill, "size_m": fp.size_m, "width_m": float(np.ptp(fp.goals_m[:, 0])),
                  "height_m": float(np.ptp(fp.goals_m[:, 2])), "layers": fp.layers, "step_m": fp.step_m}
                 for f, fp in zip(formations, placed, strict=True)],
    })
    show = Show(drones=drones, formations=tuple(shown), safety=env, title=title, meta=show_meta)
    tic = time.perf_counter()
    report = check_show(show, check)
    stage["check_s"] = time.perf_counter() - tic
    if not report.ok:
        raise ComposeError("composed show fails its safety check: " + "; ".join(v.describe() for v in report.violations))
    return ComposeResult(show=show, report=report, stage_s=stage, transitions=tuple(stats))
