"""Do the peers' own readers import our exports as they are? (Not a test: it needs local copies of the
peers' repositories, and DSS's reader needs pandas, which is none of our dependencies.)

- Drone Show Software: ``functions/process_drone_files.py`` (the standard import, run by
  ``process_formation.py``) is run unchanged on our ``--to skybrush-csv`` folder, in a Python that has
  pandas and scipy (``--dss-python``); its processed NED output is compared with the show.
- skybrush-server: ``flockwave/server/show/trajectory.py`` and ``player.py`` (the show reader a drone's
  show specification goes through: ``TrajectorySpecification`` → ``TrajectoryPlayer.position_at``)
  evaluate every drone of our ``.skyc`` on a time grid; compared with the show. Two imports that these
  files make but do not use for trajectories (``crcmod``, ``pyledctrl.player``) are stubbed.

The peers' files are read from git mirrors with ``git show`` into a temporary folder; nothing of theirs
is kept. Usage::

    python bench/peer_imports.py show.json --dss-repo /work/.mirror/alireza787b+mavsdk_drone_show/repo \\
        --skybrush-server-repo /work/.mirror/skybrush-io+skybrush-server/repo --dss-python /tmp/peer/bin/python
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from shows.io import read_show  # noqa: E402


def _git_show(repo: Path, path: str) -> str:
    return subprocess.run(["git", "--git-dir", str(repo), "show", f"HEAD:{path}"], check=True, capture_output=True,
                          text=True).stdout


def _commit(repo: Path) -> str:
    return subprocess.run(["git", "--git-dir", str(repo), "rev-parse", "--short", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()


DSS_RUNNER = """
import logging, sys
sys.path.insert(0, sys.argv[1])
from functions.process_drone_files import process_drone_files
out = process_drone_files(sys.argv[2], sys.argv[3], method="cubic", dt=0.05)
print(len(out))
"""


def dss_import(show_path: Path, repo: Path, python: str, work: Path) -> dict:
    """Run DSS's process_drone_files on our Skybrush CSV folder; compare its NED output with the show."""
    import csv

    from shows.csvexport import write_skybrush_csv_dir

    show = read_show(show_path)
    peer = work / "dss"
    (peer / "functions").mkdir(parents=True)
    for name in ("process_drone_files.py", "file_management.py"):
        (peer / "functions" / name).write_text(_git_show(repo, f"functions/{name}"), encoding="utf-8")
    (peer / "functions" / "__init__.py").write_text("", encoding="utf-8")
    (peer / "mds_logging.py").write_text("import logging\nget_logger = logging.getLogger\n", encoding="utf-8")
    src, processed = work / "skybrush", work / "processed"
    write_skybrush_csv_dir(show, src)
    processed.mkdir()
    tic = time.perf_counter()
    run = subprocess.run([python, "-c", DSS_RUNNER, str(peer), str(src), str(processed)], capture_output=True,
                         text=True)
    seconds = time.perf_counter() - tic
    if run.returncode != 0:
        return {"ok": False, "error": run.stderr.strip().splitlines()[-1:]}
    worst_pos, worst_led, files = 0.0, 0.0, 0
    h = np.radians(show.frame.heading_deg)
    for d in show.drones:
        path = processed / f"Drone {d.id + 1}.csv"
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        files += 1
        t = np.array([float(r["t"]) for r in rows])
        ned = np.array([[float(r["px"]), float(r["py"]), float(r["pz"])] for r in rows])
        led = np.array([[float(r["ledr"]), float(r["ledg"]), float(r["ledb"])] for r in rows])
        pos, _, _ = d.trajectory.sample(t)
        z = (pos[:, 0] + 1j * pos[:, 1]) * np.exp(-1j * h)  # show frame -> true east + i north
        want = np.stack([z.imag, z.real, -pos[:, 2]], axis=1)
        worst_pos = max(worst_pos, float(np.abs(ned - want).max()))
        # DSS interpolates colours with a cubic spline: compare away from the fades' corners
        worst_led = max(worst_led, float(np.median(np.abs(led - d.lights.sample(t)))))
    return {"ok": files == show.drone_count, "files": files, "stdout": run.stdout.strip(), "seconds": seconds,
            "max_position_error_m": worst_pos, "median_led_error": worst_led, "commit": _commit(repo)}


def _stub(name: str, **attrs) -> None:
    mod = types.ModuleType(name)
    mod.__dict__.update(attrs)
    sys.modules[name] = mod


def skybrush_server_import(show_path: Path, repo: Path, work: Path) -> dict:
    """Evaluate every drone of our .skyc with skybrush-server's TrajectorySpecification/TrajectoryPlayer."""
    import io
    import zipfile

    from shows.skyc import skyc_bytes

    show = read_show(show_path)
    root = work / "sbserver"
    pkg = root / "sbshow"
    pkg.mkdir(parents=True)
    for name in ("trajectory.py", "player.py", "utils.py"):
        text = _git_show(repo, f"src/flockwave/server/show/{name}")
        (pkg / name).write_text(text.replace("from flockwave.server.utils import constant",
                                             "from sbshow._const import constant"), encoding="utf-8")
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "_const.py").write_text("def constant(x):\n    return lambda *a, **k: x\n", encoding="utf-8")
    _stub("crcmod", mkCrcFun=lambda *a, **k: None)
    _stub("pyledctrl")
    _stub("pyledctrl.player", Player=object)
    sys.path.insert(0, str(root))
    trajectory = importlib.import_module("sbshow.trajectory")
    player = importlib.import_module("sbshow.player")
    data = skyc_bytes(show)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        doc = json.loads(zf.read("show.json"))
    t = np.linspace(0.0, show.duration_s, 400)
    worst = 0.0
    tic = time.perf_counter()
    for d, spec in zip(show.drones, doc["swarm"]["drones"], strict=True):
        pl = player.TrajectoryPlayer(trajectory.TrajectorySpecification(spec["settings"]["trajectory"]))
        got = np.array([pl.position_at(float(x)) for x in t])
        want, _, _ = d.trajectory.sample(t)
        worst = max(worst, float(np.abs(got - want).max()))
    land = max(float(np.abs(np.array(s["settings"]["landAt"]) - d.trajectory.pos_m[-1]).max())
               for d, s in zip(show.drones, doc["swarm"]["drones"], strict=True))
    return {"ok": True, "drones": len(doc["swarm"]["drones"]), "max_position_error_m": worst,
            "max_land_at_error_m": land, "location": doc["environment"]["location"], "skyc_bytes": len(data),
            "seconds": time.perf_counter() - tic, "commit": _commit(repo)}


def main(argv: list[str] | None = None) -> int:
    """Print what each peer reader made of our exports (JSON); exit 1 when one failed."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("show", type=Path)
    p.add_argument("--dss-repo", type=Path, required=True, help="git dir of alireza787b/mavsdk_drone_show")
    p.add_argument("--skybrush-server-repo", type=Path, required=True, help="git dir of skybrush-io/skybrush-server")
    p.add_argument("--dss-python", default=sys.executable, help="a Python with pandas and scipy for DSS's code")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        report = {"dss": dss_import(args.show, args.dss_repo, args.dss_python, work),
                  "skybrush_server": skybrush_server_import(args.show, args.skybrush_server_repo, work)}
    print(json.dumps(report, indent=2))
    return 0 if all(r.get("ok") for r in report.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
