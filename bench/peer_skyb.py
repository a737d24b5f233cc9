"""Do the Skybrush peers read our ``.skyb`` files as the show? (Not a test: it needs local git mirrors of
skybrush-server and libskybrush, a C compiler and cmake.)

- **libskybrush** (the C library the Skybrush firmware plays shows with): built from its mirror into a
  build folder outside the repository (``git archive`` + cmake + make), with a small harness of ours
  linked to it that opens each file with ``sb_binary_file_parser_init_from_buffer`` (marker, version,
  feature bits, CRC32 checked), loads the trajectory and light program with
  ``sb_trajectory_update_from_binary_file_in_memory`` / ``sb_light_program_update_from_binary_file_in_memory``
  and evaluates them with ``sb_trajectory_player_get_position_at`` and ``sb_light_player_get_color_at`` on a
  time grid; positions (mm) and colours are compared with the show file's own sampling.
- **skybrush-server** (``flockwave/server/show/formats.py``, ``trajectory.py``, ``utils.py``, run unchanged from
  its mirror): its reader (``SkybrushBinaryShowFile.read_all_blocks``, which checks the CRC32) splits our file
  into blocks; its writer (``add_trajectory`` of the ``TrajectorySpecification`` of our ``.skyc``, then
  ``add_encoded_light_program`` and ``finalize``: what it uploads to a drone from that .skyc) makes its own
  .skyb of every drone, compared byte for byte with ours and, where different, played by libskybrush too.
  ``crcmod`` is the real one when importable (``pip install crcmod``), else a stand-in and the report says so.

The peers' files are read from the mirrors with ``git`` into temporary folders; nothing of theirs is kept in
this repository. Usage::

    python bench/peer_skyb.py SHOW.json [MORE.json ...] \\
        --skybrush-server-repo /work/.mirror/skybrush-io+skybrush-server/repo \\
        --libskybrush-repo /work/.mirror/skybrush-io+libskybrush/repo [--build-dir /tmp/libskybrush-build]
"""

from __future__ import annotations

import argparse
import asyncio
import base64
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
from shows.model import Show  # noqa: E402
from shows.skyb import crc32_ap, decode_trajectory_block, encode_drone, read_skyb  # noqa: E402
from shows.skyc import skyc_show_json  # noqa: E402

HARNESS_C = r"""
/* Plays .skyb files with libskybrush: argv[1] times file (float64 seconds), argv[2] output file
   (per file, per time: x, y, z in mm, r, g, b as float64), argv[3..] the .skyb files.
   Prints one line per file: name, parser error, version, features, block types:lengths. */
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <skybrush/skybrush.h>

static uint8_t* slurp(const char* path, size_t* n) {
    FILE* fp = fopen(path, "rb");
    uint8_t* buf;
    long len;
    if (!fp) return 0;
    fseek(fp, 0, SEEK_END); len = ftell(fp); fseek(fp, 0, SEEK_SET);
    buf = malloc(len > 0 ? len : 1);
    if (fread(buf, 1, len, fp) != (size_t)len) { fclose(fp); free(buf); return 0; }
    fclose(fp); *n = (size_t)len; return buf;
}

int main(int argc, char** argv) {
    size_t nt_bytes, n, i;
    int f, err;
    double* times = (double*)slurp(argv[1], &nt_bytes);
    size_t nt = nt_bytes / sizeof(double);
    FILE* out = fopen(argv[2], "wb");
    double* row = malloc(sizeof(double) * 6 * nt);
    for (f = 3; f < argc; f++) {
        uint8_t* buf = slurp(argv[f], &n);
        sb_binary_file_parser_t parser;
        sb_trajectory_t* traj = sb_trajectory_new();
        sb_light_program_t* lights = sb_light_program_new();
        sb_trajectory_player_t tp;
        sb_light_player_t lp;
        err = sb_binary_file_parser_init_from_buffer(&parser, buf, n);
        printf("%s parser=%d", argv[f], err);
        if (err == SB_SUCCESS) {
            printf(" version=%d features=%d blocks=", sb_binary_file_parser_get_version(&parser), parser.features);
            while (sb_binary_file_is_current_block_valid(&parser)) {
                sb_binary_block_t b = sb_binary_file_get_current_block(&parser);
                printf("%d:%d,", (int)b.type, (int)b.length);
                if (sb_binary_file_seek_to_next_block(&parser) != SB_SUCCESS) break;
            }
            sb_binary_file_parser_destroy(&parser);
        }
        err = sb_trajectory_update_from_binary_file_in_memory(traj, buf, n);
        printf(" trajectory=%d", err);
        err |= sb_trajectory_player_init(&tp, traj);
        err |= sb_light_program_update_from_binary_file_in_memory(lights, buf, n);
        printf(" lights=%d\n", err);
        if (err == SB_SUCCESS) {
            sb_light_player_init(&lp, lights);
            for (i = 0; i < nt; i++) {
                sb_vector3_with_yaw_t pos;
                sb_rgb_color_t c;
                sb_trajectory_player_get_position_at(&tp, (float)times[i], &pos);
                c = sb_light_player_get_color_at(&lp, (unsigned long)llround(times[i] * 1000.0));
                row[6 * i] = pos.x; row[6 * i + 1] = pos.y; row[6 * i + 2] = pos.z;
                row[6 * i + 3] = c.red; row[6 * i + 4] = c.green; row[6 * i + 5] = c.blue;
            }
            sb_light_player_destroy(&lp);
            sb_trajectory_player_destroy(&tp);
        } else {
            for (i = 0; i < 6 * nt; i++) row[i] = NAN;
        }
        fwrite(row, sizeof(double), 6 * nt, out);
        SB_XDECREF(traj);
        SB_XDECREF(lights);
        free(buf);
    }
    fclose(out);
    return 0;
}
"""


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "--git-dir", str(repo), *args], check=True, capture_output=True, text=True).stdout


def build_harness(repo: Path, build: Path) -> Path:
    """libskybrush (HEAD of its mirror) built as a static library in ``build``, our harness linked to it."""
    src, exe = build / "src", build / "skyb_play"
    commit = _git(repo, "rev-parse", "HEAD").strip()
    stamp = build / "commit"
    if exe.exists() and stamp.exists() and stamp.read_text() == commit:
        return exe
    build.mkdir(parents=True, exist_ok=True)
    src.mkdir(exist_ok=True)
    archive = subprocess.run(["git", "--git-dir", str(repo), "archive", "HEAD"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    lib = build / "lib"
    lib.mkdir(exist_ok=True)
    subprocess.run(["cmake", str(src), "-DBUILD_TESTING=OFF", "-DCMAKE_BUILD_TYPE=Release"], cwd=lib, check=True,
                   capture_output=True)
    subprocess.run(["make", "-j2", "skybrush"], cwd=lib, check=True, capture_output=True)
    (build / "skyb_play.c").write_text(HARNESS_C, encoding="utf-8")
    subprocess.run(["cc", "-O2", "-std=gnu99", "-I", str(src / "include"), str(build / "skyb_play.c"),
                    str(lib / "src" / "libskybrush.a"), "-lstdc++", "-lm", "-o", str(exe)], check=True)
    stamp.write_text(commit)
    return exe


def play(exe: Path, files: list[Path], t_s: np.ndarray, work: Path) -> tuple[list[str], np.ndarray]:
    """libskybrush's reading of each file (one line each) and its (F, T, 6) positions (mm) and colours."""
    times, out = work / "times.f64", work / "played.f64"
    t_s.astype(np.float64).tofile(times)
    lines: list[str] = []
    chunks = []
    for i in range(0, len(files), 200):  # keep the command line short
        run = subprocess.run([str(exe), str(times), str(out), *map(str, files[i:i + 200])], check=True,
                             capture_output=True, text=True)
        lines += run.stdout.splitlines()
        chunks.append(np.fromfile(out, dtype=np.float64).reshape(-1, len(t_s), 6))
    return lines, np.concatenate(chunks)


def load_server(repo: Path, work: Path) -> tuple[types.ModuleType, types.ModuleType, str]:
    """skybrush-server's formats.py, trajectory.py and utils.py as a package of their own (``sbshowfmt``)."""
    try:
        importlib.import_module("crcmod")
        crc = "crcmod (real)"
    except ImportError:
        crc = "crcmod stand-in (shows.skyb.crc32_ap): the server's CRC is not independent here"

        def mk(poly, initCrc=0, rev=True, xorOut=0):  # noqa: N803 - crcmod's names
            if (poly, initCrc, rev, xorOut) != (0x104C11DB7, 0, True, 0):
                raise NotImplementedError("only the MAVLink FTP CRC32 is stood in for")
            return lambda data, crc=0: crc32_ap(data, crc)
        mod = types.ModuleType("crcmod")
        mod.__dict__["mkCrcFun"] = mk
        sys.modules["crcmod"] = mod
    root = work / "sbserver"
    pkg = root / "sbshowfmt"
    pkg.mkdir(parents=True)
    for name in ("formats.py", "trajectory.py", "utils.py"):
        (pkg / name).write_text(_git(repo, "show", f"HEAD:src/flockwave/server/show/{name}"), encoding="utf-8")
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    sys.path.insert(0, str(root))
    return importlib.import_module("sbshowfmt.formats"), importlib.import_module("sbshowfmt.trajectory"), crc


async def _server_write(formats, trajectory, spec: dict) -> bytes:
    async with formats.SkybrushBinaryShowFile.create_in_memory() as f:
        await f.add_trajectory(trajectory.TrajectorySpecification(spec["trajectory"]))
        await f.add_encoded_light_program(base64.b64decode(spec["lights"]["data"]))
        await f.finalize()
        return f.get_contents()


async def _server_read(formats, data: bytes) -> list[tuple[int, bytes]]:
    f = formats.SkybrushBinaryShowFile.from_bytes(data)
    blocks = await f.read_all_blocks()  # checks the CRC32 first
    return [(int(b.type), await b.read()) for b in blocks] + [(-1, bytes([f.version, int(f.features)]))]


def compare_with_server(ours: bytes, theirs: bytes) -> tuple[bool, int]:
    """Whether two files differ at most in segment durations (same blocks otherwise, same scale, start
    point and control values), and the largest gap between their segment start times (ms)."""
    a, b = read_skyb(ours), read_skyb(theirs)
    if a.block(2) != b.block(2) or [k for k, _ in a.blocks] != [k for k, _ in b.blocks]:
        return False, -1
    ta, tb = decode_trajectory_block(a.block(1)), decode_trajectory_block(b.block(1))
    if (ta.scale, ta.start_m, len(ta.segments)) != (tb.scale, tb.start_m, len(tb.segments)):
        return False, -1
    same = all(sa[2] == sb[2] for sa, sb in zip(ta.segments, tb.segments, strict=True))
    drift = max([abs(sa[0] + sa[1] - sb[0] - sb[1]) for sa, sb in zip(ta.segments, tb.segments, strict=True)] or [0])
    return same, drift


def check_show(show: Show, name: str, exe: Path, formats, trajectory, work: Path, samples: int) -> dict:
    """Everything the peers make of our .skyb files of one show, against the show itself."""
    tic = time.perf_counter()
    ours = [encode_drone(show, i) for i in range(show.drone_count)]
    encode_s = time.perf_counter() - tic
    specs = [d["settings"] for d in skyc_show_json(show)["swarm"]["drones"]]
    theirs = [asyncio.run(_server_write(formats, trajectory, s)) for s in specs]
    read_back = [asyncio.run(_server_read(formats, b)) for b in ours]
    server_reader_ok = all(
        rb[-1][1] == bytes([2, 1]) and [k for k, _ in rb[:-1]] == [1, 2] and rb[:-1] == list(read_skyb(b).blocks)
        for rb, b in zip(read_back, ours, strict=True))
    same_bytes = sum(a == b for a, b in zip(ours, theirs, strict=True))
    structure = [compare_with_server(a, b) for a, b in zip(ours, theirs, strict=True)]
    same_lights = sum(read_skyb(a).block(2) == read_skyb(b).block(2) for a, b in zip(ours, theirs, strict=True))
    folder = work / name
    folder.mkdir()
    files, server_files = [], []
    for i, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        (folder / f"ours{i}.skyb").write_bytes(a)
        (folder / f"server{i}.skyb").write_bytes(b)
        files.append(folder / f"ours{i}.skyb")
        server_files.append(folder / f"server{i}.skyb")
    t = np.linspace(0.0, show.duration_s + 2.0, samples)
    tic = time.perf_counter()
    lines, got = play(exe, files, t, work)
    _, got_server = play(exe, server_files, t, work)
    play_s = time.perf_counter() - tic
    # negative control: one flipped bit in a trajectory value must fail both CRC checks
    bad = bytearray(ours[0])
    bad[20] ^= 0x04
    (folder / "corrupt.skyb").write_bytes(bytes(bad))
    corrupt_line = play(exe, [folder / "corrupt.skyb"], t[:2], work)[0][0]
    try:
        asyncio.run(_server_read(formats, bytes(bad)))
        server_refused = "read it"
    except RuntimeError as exc:
        server_refused = str(exc)
    parsed_ok = all(" parser=0 version=2 features=1 blocks=1:" in ln and ln.endswith("trajectory=0 lights=0")
                    for ln in lines)
    want_pos, _, _ = show.sample_positions(t)  # (N, T, 3)
    want_rgb = np.round(show.sample_colours(t))
    pos_err = np.abs(got[:, :, :3] / 1000.0 - want_pos)
    server_err = np.abs(got_server[:, :, :3] / 1000.0 - want_pos)
    rgb_diff = np.abs(got[:, :, 3:] - want_rgb).max(axis=2)  # (N, T)
    mismatch = rgb_diff > 1
    # how far each mismatched instant is from the nearest light keyframe (times are 20 ms ticks there)
    near = []
    for n, k in zip(*np.nonzero(mismatch), strict=True):
        near.append(float(np.abs(show.drones[n].lights.t_s - t[k]).min()))
    return {
        "show": name, "drones": show.drone_count, "duration_s": round(show.duration_s, 3), "instants": samples,
        "skyb_bytes_total": sum(map(len, ours)), "skyb_bytes_max": max(map(len, ours)),
        "encode_s": round(encode_s, 3),
        "libskybrush_parsed_ok": f"{sum(1 for ln in lines if 'parser=0' in ln)}/{len(lines)}" if parsed_ok else lines[:3],
        "libskybrush_max_position_error_m": float(pos_err.max()),
        "libskybrush_colour_mismatches": int(mismatch.sum()), "colour_samples": int(mismatch.size),
        "libskybrush_max_colour_diff": int(rgb_diff.max()),
        "mismatches_within_10ms_of_a_light_keyframe": int(sum(d <= 0.0100001 for d in near)),
        "skybrush_server_reader_ok": server_reader_ok,
        "scales": sorted({read_skyb(b).block(1)[0] for b in ours}),
        "corrupted_copy_libskybrush": corrupt_line.split(" ", 1)[1][:40],
        "corrupted_copy_skybrush_server": server_refused[:60],
        "identical_to_skybrush_server_writer": f"{same_bytes}/{show.drone_count}",
        "light_block_identical": f"{same_lights}/{show.drone_count}",
        "same_as_server_but_segment_durations": f"{sum(ok for ok, _ in structure)}/{show.drone_count}",
        "server_timeline_vs_ours_max_ms": max(d for _, d in structure),
        "server_writer_file_max_position_error_m": float(server_err.max()),
        "play_s": round(play_s, 2),
    }


def main(argv: list[str] | None = None) -> int:
    """Print what libskybrush and skybrush-server make of our .skyb files (JSON); exit 1 when one failed."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("shows", type=Path, nargs="+")
    p.add_argument("--skybrush-server-repo", type=Path, required=True, help="git dir of skybrush-io/skybrush-server")
    p.add_argument("--libskybrush-repo", type=Path, required=True, help="git dir of skybrush-io/libskybrush")
    p.add_argument("--build-dir", type=Path, default=Path(tempfile.gettempdir()) / "clipswarm-libskybrush",
                   help="where libskybrush and the harness are built (outside the repository; reused)")
    p.add_argument("--samples", type=int, default=2001, help="instants per drone, 0 to the end + 2 s")
    args = p.parse_args(argv)
    exe = build_harness(args.libskybrush_repo, args.build_dir)
    report: dict = {"libskybrush_commit": _git(args.libskybrush_repo, "rev-parse", "--short", "HEAD").strip(),
                    "skybrush_server_commit": _git(args.skybrush_server_repo, "rev-parse", "--short", "HEAD").strip()}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        formats, trajectory, crc = load_server(args.skybrush_server_repo, work)
        report["crc"] = crc
        report["shows"] = [check_show(read_show(s), f"{i}-{s.stem}", exe, formats, trajectory, work, args.samples)
                           for i, s in enumerate(args.shows)]
    print(json.dumps(report, indent=2))
    ok = all(isinstance(r["libskybrush_parsed_ok"], str) and r["skybrush_server_reader_ok"] for r in report["shows"])
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
