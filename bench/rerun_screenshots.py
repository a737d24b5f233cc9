"""Screenshots of every recording kind clipswarm writes, from the real Rerun viewer, headless.

    nice .venv/bin/python bench/rerun_screenshots.py [--out docs] [--work /tmp/clipswarm-shots] [--reuse]

Builds the recordings with the product's own commands (review of shows/examples/demo_30.json,
``shape heart --rerun``, ``plan "heart, star" --rerun``, ``rehearse`` of demo_5.json with a link-loss
fault), then opens each in a headless viewer (``rerun_cli/rerun`` of the installed rerun-sdk, driven by
``rerun.experimental.ViewerClient``), waits until the file has loaded, moves the time cursor to
chosen times, and saves ``docs/rerun-<kind>-<n>.png``. It prints each view's error/warning reports
and exits 1 if any view reports an error (e.g. "2D visualizers require a pinhole ancestor").

Why not ``rerun --headless --screenshot-to x.png file.rrd``: that screenshot fires on the first
frame, before the file has loaded. The client waits for ``get_state().loading`` to empty instead.

Headless needs a Vulkan adapter: on a machine without a GPU install Mesa's software one
(Debian: ``apt-get install -y mesa-vulkan-drivers``); this script selects lavapipe when present.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAVAPIPE = Path("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json")

#: kind -> (timeline, [(time, caption)]); durations in show seconds, sequences as iterations
SHOTS = {
    "review": ("show_time", [(45.0, "circle on"), (61.0, "heart on"), (53.0, "transition")]),
    "shape": ("iteration", [(1, "first iteration"), (999, "final drones")]),
    "plan": ("show_time", [(None, "heart on"), (None, "star on")]),
    "flight": ("show_time", [(20.0, "circle flown"), (30.0, "square flown")]),
}


def run(cmd: list[str], **kw) -> None:
    """Run one product command, echoing it."""
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT, **kw)


def build(work: Path) -> dict[str, Path]:
    """Write the four recordings into ``work`` with the product's commands."""
    exe = [sys.executable, "-m", "clipswarm"]
    work.mkdir(parents=True, exist_ok=True)
    out = {k: work / f"{k}.rrd" for k in SHOTS}
    run([*exe, "review", "shows/examples/demo_30.json", "--save", str(out["review"])])
    budget = ["--population", "120", "--iterations", "6", "--no-progress"]
    run([*exe, "shape", "heart", "--drones", "30", "--seed", "0", "--out", str(work / "shapes"),
         "--rerun", str(out["shape"]), *budget])
    run([*exe, "plan", "heart, star", "--drones", "20", "--seed", "1", "--out", str(work / "plan.json"),
         "--cache", str(work / "cache"), "--rerun", str(out["plan"]), *budget])
    faults = work / "faults.txt"
    faults.write_text("link_loss:sysid=3,at=18,duration=3\n", encoding="utf-8")
    run([*exe, "rehearse", "shows/examples/demo_5.json", "--speedup", "6", "--faults", str(faults),
         "--report", str(work / "flight.json"), "--rerun", str(out["flight"])])
    return out


def plan_times(work: Path) -> list[float]:
    """Mid-hold time of each formation of the plan."""
    show = json.loads((work / "plan.json").read_text(encoding="utf-8"))
    return [(f["t_start_s"] + f["t_end_s"]) / 2 for f in show["formations"]]


def screenshot(rrd: Path, timeline: str, times: list, stem: Path, port: int) -> list[str]:
    """Screenshots of ``rrd`` at ``times`` on ``timeline``: stem-<n>.png; the views' error reports."""
    import rerun_cli
    from rerun.experimental import ViewerClient

    exe = str(Path(rerun_cli.__file__).with_name("rerun"))
    viewer = ViewerClient.spawn(headless=True, port=port, executable_path=exe, hide_welcome_screen=True)
    errors: list[str] = []
    try:
        viewer.open(str(rrd.resolve()))
        end = time.monotonic() + 60
        while True:  # the file has loaded: nothing loading, and the recording has its timelines
            state = viewer.get_state()
            rec = state.recordings[0] if state.recordings else None
            if not state.loading and rec is not None and any(t.name == timeline for t in rec.timelines):
                break
            if time.monotonic() > end:
                raise RuntimeError(f"{rrd} did not load within 60 s")
            time.sleep(0.2)
        last = next(t for t in rec.timelines if t.name == timeline).end
        for n, t in enumerate(times):
            if timeline == "iteration":
                viewer.set_time(timeline, sequence=min(int(t), int(last)), play_state="paused")
            else:
                viewer.set_time(timeline, duration=float(t), play_state="paused")
            time.sleep(2.0)  # let the software rasterizer paint a few frames at the new time
            path = stem.parent / f"{stem.name}-{n}.png"
            viewer.save_screenshot(str(path.resolve()))
            for view in viewer.get_state().views:
                for rep in view.reports:
                    line = f"{path.name}: view {view.name!r}: {rep.severity}: {rep.summary}"
                    print(line)
                    if rep.severity == "error":
                        errors.append(line)
            print(f"wrote {path} ({timeline} = {t})", flush=True)
    finally:
        viewer.quit()
    return errors


def main(argv: list[str] | None = None) -> int:
    """Build the recordings (unless --reuse) and take every screenshot; exit 1 on any view error."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=ROOT / "docs", help="folder of the PNGs (default: docs)")
    p.add_argument("--work", type=Path, default=Path("/tmp/clipswarm-shots"), help="folder of the recordings")
    p.add_argument("--reuse", action="store_true", help="use the recordings already in --work")
    p.add_argument("--only", choices=sorted(SHOTS), action="append", help="only these kinds")
    p.add_argument("--port", type=int, default=9877, help="port of the headless viewer")
    args = p.parse_args(argv)
    if LAVAPIPE.exists() and "VK_ICD_FILENAMES" not in os.environ:
        os.environ["VK_ICD_FILENAMES"] = str(LAVAPIPE)  # software Vulkan where there is no GPU driver
    rrds = {k: args.work / f"{k}.rrd" for k in SHOTS} if args.reuse else build(args.work)
    errors: list[str] = []
    for kind, (timeline, shots) in SHOTS.items():
        if args.only and kind not in args.only:
            continue
        times = plan_times(args.work) if kind == "plan" else [t for t, _ in shots]
        errors += screenshot(rrds[kind], timeline, times, args.out / f"rerun-{kind}", args.port)
    if errors:
        print(f"{len(errors)} view error(s)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
