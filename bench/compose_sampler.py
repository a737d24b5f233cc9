"""Cost of sampling a whole fleet at one instant (what a GCS setpoint loop does each tick).

Prints, per fleet size, milliseconds per instant with shows.sampler.FleetSampler and with a loop
over Trajectory.sample, on composed shows of six synthetic formations.

    nice .venv/bin/python bench/compose_sampler.py [--sizes 30 100 300 1000]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from planner.compose import FormationInput, compose_show
from planner.compose.synthetic import SHAPE_RGB, SHAPES, synthetic_points
from shows.sampler import FleetSampler


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per fleet size."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    p.add_argument("--instants", type=int, default=400, help="instants timed per size")
    args = p.parse_args(argv)
    print(f"{'drones':>6} {'fleet_ms':>9} {'loop_ms':>8} {'speedup':>8}")
    for n in args.sizes:
        forms = [FormationInput(w, synthetic_points(w, n), w, SHAPE_RGB[w]) for w in SHAPES]
        show = compose_show(forms, n).show
        times = np.random.default_rng(0).uniform(0, show.duration_s, args.instants)
        sampler = FleetSampler(show)
        tic = time.perf_counter()
        for t in times:
            sampler.state(float(t))
            sampler.colours(float(t))
        fleet = (time.perf_counter() - tic) / len(times) * 1e3
        tic = time.perf_counter()
        for t in times[:40]:
            for d in show.drones:
                d.trajectory.sample(t)
                d.lights.sample(t)
        loop = (time.perf_counter() - tic) / 40 * 1e3
        print(f"{n:>6} {fleet:>9.3f} {loop:>8.2f} {loop / fleet:>8.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
