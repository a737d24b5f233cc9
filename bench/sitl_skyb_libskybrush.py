"""Does the SITL's firmware-side .skyb reader (sitl/skyb.py) play shows as the Skybrush firmware does? (Not a
test: it needs the libskybrush git mirror, a C compiler and cmake.)

libskybrush at the commit Skybrush's ArduPilot fork pins (CMCopter-4.5: modules/libskybrush c969b6fc) is built
into a folder outside the repository (``git archive`` + cmake + make; ``-Werror`` dropped: gcc 12 warns at that
commit) with a small harness of ours that loads each file as the fork's loader does
(``sb_trajectory_init_from_binary_file_in_memory``, ``sb_light_program_init_from_binary_file_in_memory``),
evaluates position, velocity and acceleration (``sb_trajectory_player_get_*_at``) and the light
(``sb_light_player_get_color_at``) on a time grid, and runs ``sb_trajectory_stats_calculator_run`` with the
fork's settings (mm; min ascent = preferred descent = SHOW_TAKEOFF_ALT; takeoff speed WPNAV_SPEED_UP,
acceleration WPNAV_ACCEL_Z). The same files go through ``sitl.skyb``; the differences are printed.

Files: every drone of the given show files as our exporter writes them (``shows.skyb.encode_drone``), and
light programs built from the bytecode description (fades, loops, WAIT_UNTIL, JUMP, RESET_CLOCK, grays).

    python bench/sitl_skyb_libskybrush.py shows/examples/demo_5.json shows/examples/demo_30.json \\
        --libskybrush-repo /work/.mirror/skybrush-io+libskybrush/repo [--build-dir /tmp/libskybrush-c969b6fc]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sitl.skyb import BLOCK_LIGHT_PROGRAM, BLOCK_TRAJECTORY, LightPlayer, parse_skyb, trajectory_stats  # noqa: E402
from tests.sitl import skybfactory as sf  # noqa: E402

FORK_PIN = "c969b6fc"

HARNESS_C = r"""
/* argv[1] times (float64 s), argv[2] output (float64: per time x y z vx vy vz ax ay az r g b),
   argv[3] min_ascent_mm, argv[4] speed_mm_s, argv[5] accel_mm_s2, argv[6..] .skyb files.
   Prints per file: error codes, takeoff, landing, earliest_above, duration_msec, start_to_end. */
#include <stdio.h>
#include <stdlib.h>
#include <skybrush/skybrush.h>

static uint8_t* slurp(const char* path, size_t* n) {
    FILE* fp = fopen(path, "rb"); uint8_t* buf; long len;
    if (!fp) return 0;
    fseek(fp, 0, SEEK_END); len = ftell(fp); fseek(fp, 0, SEEK_SET);
    buf = malloc(len + 32); *n = fread(buf, 1, len, fp); fclose(fp); return buf;
}

int main(int argc, char** argv) {
    size_t nt, i; int f;
    double* times; uint8_t* tb = slurp(argv[1], &nt);
    FILE* out = fopen(argv[2], "wb");
    times = (double*) tb; nt /= sizeof(double);
    for (f = 6; f < argc; f++) {
        size_t n; uint8_t* buf = slurp(argv[f], &n);
        sb_trajectory_t traj; sb_trajectory_player_t tp; sb_light_program_t prog; sb_light_player_t lp;
        sb_trajectory_stats_calculator_t calc; sb_trajectory_stats_t st;
        int e1 = sb_trajectory_init_from_binary_file_in_memory(&traj, buf, n);
        int e2 = sb_light_program_init_from_binary_file_in_memory(&prog, buf, n);
        int e3;
        if (e1) sb_trajectory_init_empty(&traj);
        if (e2) sb_light_program_init_empty(&prog);
        sb_trajectory_player_init(&tp, &traj);
        sb_light_player_init(&lp, &prog);
        sb_trajectory_stats_calculator_init(&calc, 1000.0f);
        calc.min_ascent = atof(argv[3]); calc.preferred_descent = calc.min_ascent;
        calc.takeoff_speed = atof(argv[4]); calc.acceleration = atof(argv[5]);
        e3 = sb_trajectory_stats_calculator_run(&calc, &traj, &st);
        printf("%d %d %d %.6f %.6f %.6f %u %.3f\n", e1, e2, e3, st.takeoff_time_sec, st.landing_time_sec,
               st.earliest_above_sec, st.duration_msec, st.start_to_end_distance_xy);
        for (i = 0; i < nt; i++) {
            sb_vector3_with_yaw_t p, v, a; sb_rgb_color_t c; double row[12];
            float t = (float) times[i];
            sb_trajectory_player_get_position_at(&tp, t, &p);
            sb_trajectory_player_get_velocity_at(&tp, t, &v);
            sb_trajectory_player_get_acceleration_at(&tp, t, &a);
            c = sb_light_player_get_color_at(&lp, (unsigned long) (times[i] * 1000.0 + 0.5));
            row[0] = p.x; row[1] = p.y; row[2] = p.z; row[3] = v.x; row[4] = v.y; row[5] = v.z;
            row[6] = a.x; row[7] = a.y; row[8] = a.z; row[9] = c.red; row[10] = c.green; row[11] = c.blue;
            fwrite(row, sizeof(double), 12, out);
        }
        sb_light_player_destroy(&lp); sb_trajectory_player_destroy(&tp);
        free(buf);
    }
    fclose(out);
    return 0;
}
"""


def build(repo: Path, build_dir: Path) -> Path:
    """libskybrush at the fork's pin and the harness; returns the harness executable."""
    exe = build_dir / "play"
    if exe.exists():
        return exe
    src = build_dir / "src"
    src.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "--git-dir", str(repo), "archive", FORK_PIN], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    cml = src / "CMakeLists.txt"
    cml.write_text(cml.read_text().replace(" -Werror", ""))
    b = build_dir / "build"
    b.mkdir(exist_ok=True)
    subprocess.run(["cmake", str(src), "-DCMAKE_BUILD_TYPE=Release"], cwd=b, check=True, capture_output=True)
    subprocess.run(["make", "-j2", "skybrush"], cwd=b, check=True, capture_output=True)
    (build_dir / "play.c").write_text(HARNESS_C)
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(build_dir / "play.c"), f"-I{src / 'include'}",
                    str(b / "src" / "libskybrush.a"), "-lstdc++", "-lm"], check=True)
    return exe


def light_programs() -> list[tuple[str, bytes]]:
    """Bytecode from the description, with the commands a trajectory file's exporter never writes."""
    red, green, blue = (255, 0, 0), (0, 255, 0), (0, 0, 255)
    progs = {
        "fades and a loop": sf.set_color(red, 50) + sf.fade(green, 37) + sf.loop(3, sf.fade(blue, 11) + sf.set_color(red, 7))
        + sf.sleep(9) + bytes([0x09, 77]) + sf.varint(13) + bytes([0x0B]) + sf.varint(25) + sf.END,
        "wait-until and gray": sf.set_color((10, 20, 30), 5) + sf.wait_until(200) + bytes([0x05, 99]) + sf.varint(40)
        + bytes([0x0A]) + sf.varint(60) + sf.END,
        "reset clock and jump": sf.set_color(red, 25) + bytes([0x0E]) + sf.set_color(green, 25)
        + bytes([0x0C, 2]) + sf.fade(blue, 10) + bytes([0x0D]) + bytes([0x12]) + sf.varint(0),
        "nested loops": sf.loop(2, sf.loop(3, sf.set_color(red, 3) + sf.set_color(blue, 2)) + sf.fade((0, 0, 0), 10))
        + sf.set_color(green, 1) + sf.END,
    }
    traj = sf.trajectory_block((0.0, 0.0, 0.0), [(2000, [], [], [3000.0]), (3000, [], [], [0.0])])
    return [(name, sf.skyb_file([(BLOCK_TRAJECTORY, traj), (BLOCK_LIGHT_PROGRAM, code)])) for name, code in progs.items()]


def main(argv: list[str] | None = None) -> int:
    """Build, play, compare, print."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("shows", nargs="*", type=Path)
    p.add_argument("--libskybrush-repo", type=Path, required=True)
    p.add_argument("--build-dir", type=Path, default=Path(tempfile.gettempdir()) / f"libskybrush-{FORK_PIN}")
    p.add_argument("--takeoff-alt-m", type=float, default=2.5, help="SHOW_TAKEOFF_ALT")
    p.add_argument("--speed-up-m-s", type=float, default=2.5, help="WPNAV_SPEED_UP")
    p.add_argument("--accel-z-m-s2", type=float, default=1.0, help="WPNAV_ACCEL_Z")
    args = p.parse_args(argv)
    exe = build(args.libskybrush_repo, args.build_dir)
    files: list[tuple[str, bytes]] = []
    if args.shows:
        from shows.io import read_show
        from shows.skyb import encode_drone

        for path in args.shows:
            show = read_show(path)
            files += [(f"{path.name} drone {i + 1}", encode_drone(show, i)) for i in range(show.drone_count)]
    files += light_programs()
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for k, (_, data) in enumerate(files):
            fp = Path(tmp) / f"f{k}.skyb"
            fp.write_bytes(data)
            paths.append(str(fp))
        dur = max(parse_skyb(d).trajectory.duration_s for _, d in files)  # type: ignore[union-attr]
        # a 20 ms grid (the light ticks) plus odd times between ticks and beyond the end
        times = np.unique(np.concatenate([np.arange(0.0, dur + 2.0, 0.02), np.arange(0.0037, dur + 2.0, 0.0713)]))
        (Path(tmp) / "t.bin").write_bytes(times.astype(np.float64).tobytes())
        alt, speed, accel = int(args.takeoff_alt_m * 100) * 10.0, args.speed_up_m_s * 1000, args.accel_z_m_s2 * 1000
        res = subprocess.run([str(exe), str(Path(tmp) / "t.bin"), str(Path(tmp) / "o.bin"), str(alt), str(speed),
                              str(accel), *paths], check=True, capture_output=True, text=True)
        rows = np.frombuffer((Path(tmp) / "o.bin").read_bytes(), dtype=np.float64).reshape(len(files), len(times), 12)
    print(f"libskybrush {FORK_PIN} (the fork's pin) vs sitl.skyb: {len(files)} files, {len(times)} times each")
    worst = {"pos_mm": 0.0, "vel_mm_s": 0.0, "acc_mm_s2": 0.0, "rgb": 0, "takeoff_s": 0.0, "landing_s": 0.0}
    mismatched_rgb = 0
    for (name, data), line, ref in zip(files, res.stdout.splitlines(), rows, strict=True):
        e1, e2, e3, tk, ld, _early, _dms, _xy = line.split()
        f = parse_skyb(data)
        tr = f.trajectory
        assert tr is not None and (e1, e2, e3) == ("0", "0", "0"), (name, line)
        player = LightPlayer(f.light_program or b"")
        ours = np.array([[*tr.position_mm(t), *tr.velocity_mm_s(t), *tr.acceleration_mm_s2(t),
                          *player.color_at(int(t * 1000 + 0.5))] for t in times])
        worst["pos_mm"] = max(worst["pos_mm"], float(np.abs(ours[:, :3] - ref[:, :3]).max()))
        worst["vel_mm_s"] = max(worst["vel_mm_s"], float(np.abs(ours[:, 3:6] - ref[:, 3:6]).max()))
        worst["acc_mm_s2"] = max(worst["acc_mm_s2"], float(np.abs(ours[:, 6:9] - ref[:, 6:9]).max()))
        d_rgb = np.abs(ours[:, 9:] - ref[:, 9:]).max(axis=1)
        worst["rgb"] = max(worst["rgb"], int(d_rgb.max()))
        mismatched_rgb += int((d_rgb > 0).sum())
        st = trajectory_stats(tr, alt, speed, accel)
        if np.isfinite(float(tk)):
            worst["takeoff_s"] = max(worst["takeoff_s"], abs(st.takeoff_time_s - float(tk)))
        worst["landing_s"] = max(worst["landing_s"], abs(st.landing_time_s - float(ld)))
        if d_rgb.max() > 0 or abs(st.landing_time_s - float(ld)) > 1e-3:
            print(f"  {name}: rgb differs at {int((d_rgb > 0).sum())} times (max {d_rgb.max():.0f}); "
                  f"takeoff {st.takeoff_time_s:.4f} vs {float(tk):.4f} s, landing {st.landing_time_s:.4f} vs {float(ld):.4f} s")
    print("largest differences: " + ", ".join(f"{k} {v:.4g}" for k, v in worst.items())
          + f"; colour samples that differ: {mismatched_rgb} of {len(files) * len(times)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
