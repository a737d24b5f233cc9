"""Compose and verify shows of 30 to 1,000 drones through six synthetic formations.

Prints, per fleet size: seconds per stage (placement, Hungarian assignment, transition planning,
whole-show check), the closest pair, total flown path length against straight lines, transition
methods used, and the number of violations (must be 0); then, per formation, how it was filled
(contour or solid), its width and height as the audience sees it, its depth layers and the spacing of
neighbours as seen (outline and lattice step).

Each formation is given to the composer as the search would give it: M points evenly along the
outline, M = the fleet (contour) or the search's M (``fill_search_drones``, 30) where the fill places
the drones.

    nice .venv/bin/python bench/compose_scale.py [--sizes 30 100 300 1000] [--fill auto] [--save-dir DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from planner.compose import ComposeConfig, ComposeError, FormationInput, compose_show
from planner.compose.config import FILL_MODES
from planner.compose.fill import search_drones
from planner.compose.synthetic import SHAPE_RGB, SHAPES, synthetic_points
from shows.safety import CheckConfig


def run(n: int, save_dir: Path | None, cfg: ComposeConfig) -> dict:
    """Compose, check and (optionally) save the show of n drones; returns the figures."""
    m = search_drones(n, cfg)
    forms = [FormationInput(w, synthetic_points(w, m), w, SHAPE_RGB[w]) for w in SHAPES]
    tic = time.perf_counter()
    result = compose_show(forms, n, cfg, title=f"bench {n} drones", path_stats=True,
                          check=CheckConfig())
    total = time.perf_counter() - tic
    flown = sum(t.path_m or 0.0 for t in result.transitions)
    straight = sum(t.straight_m or 0.0 for t in result.transitions)
    methods = [t.method for t in result.transitions]
    layers = max(t.layers for t in result.transitions)
    if save_dir is not None:
        from planner.compose.storyboard import storyboard_png
        from shows.io import write_atomic, write_show
        from shows.plots import report_png

        save_dir.mkdir(parents=True, exist_ok=True)
        write_show(result.show, save_dir / f"bench_{n}.json")
        write_atomic(save_dir / f"bench_{n}.png", storyboard_png(result.show))
        write_atomic(save_dir / f"bench_{n}.check.png", report_png(result.report, f"bench {n} drones"))
    r = result.report
    return {
        "drones": n, "total_s": total, **result.stage_s, "duration_s": result.show.duration_s,
        "closest_m": r.closest.distance_m, "closest_t_s": r.closest.t_s, "flown_m": flown, "straight_m": straight,
        "methods": methods, "layers": layers, "violations": len(r.violations),
        "max_speed_xy": r.max_speed_xy.value, "max_speed_z": r.max_speed_z.value, "max_accel": r.max_accel.value,
        "max_alt": r.max_altitude.value, "fill": result.show.meta["fill"],
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per fleet size."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    p.add_argument("--spacing-m", type=float, default=ComposeConfig().spacing_m,
                   help="formation spacing (0: CAPT-safe default; e.g. 3.1 forces stagger/ORCA transitions)")
    p.add_argument("--fill", choices=FILL_MODES, default="auto", help="how the drones take each shape (default: auto)")
    p.add_argument("--save-dir", type=Path, default=None, help="also write each show, storyboard and check PNG here")
    args = p.parse_args(argv)
    print(f"{'drones':>6} {'place_s':>8} {'assign_s':>8} {'transit_s':>9} {'check_s':>8} {'total_s':>8} "
          f"{'show_s':>7} {'closest_m':>9} {'flown/straight':>14} {'layers':>6} {'viol':>4}  methods")
    bad = 0
    shapes: list[str] = []
    for n in args.sizes:
        try:
            f = run(n, args.save_dir, replace(ComposeConfig(), spacing_m=args.spacing_m, fill=args.fill))
        except ComposeError as exc:
            print(f"{n:>6} FAILED: {exc}", flush=True)
            bad += 1
            continue
        bad += f["violations"]
        counts = {m: f["methods"].count(m) for m in dict.fromkeys(f["methods"])}
        print(f"{n:>6} {f['placement_s']:>8.3f} {f['assignment_s']:>8.3f} {f['transitions_s']:>9.3f} "
              f"{f['check_s']:>8.2f} {f['total_s']:>8.2f} {f['duration_s']:>7.1f} {f['closest_m']:>9.3f} "
              f"{f['flown_m'] / f['straight_m']:>14.6f} {f['layers']:>6} {f['violations']:>4}  {counts}"
              f"   (max v_xy {f['max_speed_xy']:.2f}, v_z {f['max_speed_z']:.2f} m/s, a {f['max_accel']:.2f} m/s², "
              f"alt {f['max_alt']:.1f} m)", flush=True)
        shapes.append(f"{n:>6}  " + "  ".join(
            f"{x['word']} {x['fill']} {x['width_m']:.0f}x{x['height_m']:.0f} m L{x['layers']} {x['step_m']:.1f} m"
            for x in f["fill"]))
    print("per formation: fill, width x height as seen, depth layers, neighbour spacing as seen")
    print("\n".join(shapes))
    print("zero violations at every size" if bad == 0 else f"FAILED OR VIOLATED: {bad} size(s)")
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    sys.exit(main())
