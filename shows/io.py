"""Show files: JSON (de)serialisation with strict validation, and atomic writes.

The reader rejects unknown formats and versions and every malformed field (missing, wrong type,
NaN/infinite, out of its bounds, non-increasing times, wrong drone counts, over-long text, too deep
nesting) with a :class:`ShowFileError` whose one-line message names the field, e.g.
``drones[3].trajectory.t_s: times must be strictly increasing (index 5)``. Every number is bounded
(times within a day, positions within 1,000 km, speeds within 10 km/s, a latitude on the globe), so
whatever it accepts can be checked, exported, plotted and flown without overflow or a memory blow-up.

Writers never write onto anything but a regular file (a device, FIFO or folder in the way is an
:class:`OutputError`), write through a temp file in the same folder and a rename, and sweep the temp
files a killed writer left (their names carry the writer's pid). :class:`AtomicOutputs` writes several
outputs so that either all of them change or none does; :func:`replace_dir` does it for folders.
"""

from __future__ import annotations

import json
import math
import os
import re
import secrets
import shutil
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import OutputError, OutputPathError, SettingError, ShowFileError, UnsupportedVersionError
from .model import (
    FORMAT_ID,
    FORMAT_VERSION,
    SUPPORTED_VERSIONS,
    Drone,
    Formation,
    Frame,
    LightProgram,
    SafetyEnvelope,
    Show,
    Trajectory,
)

#: Units and frame description written into (and required in) every version-1 file.
UNITS_V1 = {"length": "m", "time": "s", "velocity": "m/s", "colour": "rgb8"}
FRAME_TYPE_V1 = "ENU"
FRAME_AXES_V1 = "x east, y north, z up; metres from the origin on the ground"
INTERPOLATION_V1 = "cubic-hermite"

#: Bounds on what a show file may hold (beyond them a file is refused, naming the field).
MAX_FILE_BYTES = 1 << 30
MAX_TIME_S = 86_400.0
#: Shortest time between two keyframes (Skybrush's own files count in milliseconds).
MIN_STEP_S = 1e-3
MAX_ABS_POS_M = 1.0e6
MAX_ABS_VEL_M_S = 1.0e4
MAX_ABS_SCORE = 1.0e6
MAX_DRONES = 100_000
#: How far a drone's home may lie from the ground (z = 0) and, horizontally, from its trajectory's first
#: position, m: the home is the spot it takes off from, under where its show starts
HOME_TOLERANCE_M = 0.05
MAX_KEYFRAMES = 10_000_000
#: Longest text of each string field (characters); meta strings and keys share the last one.
MAX_TEXT = {"title": 1_000, "word": 200, "prompt": 1_000, "colour": 100, "scorer": 1_000, "meta": 10_000}
MAX_META_DEPTH = 16
MAX_META_ITEMS = 100_000


# ----------------------------------------------------------------------------- writing


def _floats(a: np.ndarray) -> list:
    return np.asarray(a, dtype=np.float64).tolist()


def show_to_dict(show: Show) -> dict[str, Any]:
    """The JSON-ready dict of a show (the current format version)."""
    fr = show.frame
    origin = None
    if fr.origin_lat_deg is not None:
        origin = {"lat_deg": fr.origin_lat_deg, "lon_deg": fr.origin_lon_deg, "alt_m": fr.origin_alt_m}
    return {
        "format": FORMAT_ID,
        "version": FORMAT_VERSION,
        "title": show.title,
        "units": dict(UNITS_V1),
        "frame": {"type": FRAME_TYPE_V1, "axes": FRAME_AXES_V1, "origin": origin, "heading_deg": fr.heading_deg},
        "safety": {k: float(v) for k, v in vars(show.safety).items()},
        "duration_s": show.duration_s,
        "drone_count": show.drone_count,
        "meta": show.meta,
        "formations": [
            {
                "word": f.word,
                "prompt": f.prompt,
                "colour": f.colour,
                "colour_rgb": [int(c) for c in f.colour_rgb],
                "scorer": f.scorer,
                "score": float(f.score),
                "t_start_s": float(f.t_start_s),
                "t_end_s": float(f.t_end_s),
                "contour": _floats(f.contour),
            }
            for f in show.formations
        ],
        "drones": [
            {
                "id": d.id,
                "home_m": [float(x) for x in d.home_m],
                "trajectory": {
                    "interpolation": INTERPOLATION_V1,
                    "t_s": _floats(d.trajectory.t_s),
                    "pos_m": _floats(d.trajectory.pos_m),
                    "vel_m_s": _floats(d.trajectory.vel_m_s),
                },
                "lights": {
                    "t_s": _floats(d.lights.t_s),
                    "rgb": d.lights.rgb.astype(int).tolist(),
                    "fade": d.lights.fade.astype(bool).tolist(),
                },
            }
            for d in show.drones
        ],
    }


def show_to_json(show: Show) -> str:
    """The show file text: one top-level key, formation or drone per line (diff-friendly, compact)."""
    d = show_to_dict(show)
    dumps = lambda v: json.dumps(v, separators=(",", ":"), allow_nan=False)  # noqa: E731
    lines = []
    for key, value in d.items():
        if key in ("formations", "drones"):
            inner = ",\n".join("  " + dumps(item) for item in value)
            lines.append(f'"{key}":[\n{inner}\n]' if value else f'"{key}":[]')
        else:
            lines.append(f"{json.dumps(key)}:{dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[0-9a-f]{8}\.tmp(\.d)?$")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # exists, not ours
        return True
    return True


def sweep_stale_temps(path: str | Path) -> int:
    """Remove the temp files (and folders) a killed writer of ``path`` left beside it: those named
    ``.<name>.<pid>-<hex>.tmp[.d]`` whose pid is gone. Returns how many were removed."""
    path = Path(path)
    removed = 0
    try:
        entries = list(os.scandir(path.parent if str(path.parent) else "."))
    except OSError:
        return 0
    for entry in entries:
        m = _TEMP.match(entry.name)
        if not m or m.group("name") != path.name or _pid_alive(int(m.group("pid"))):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path)
            else:
                os.unlink(entry.path)
            removed += 1
        except OSError:
            pass
    return removed


def temp_path(path: str | Path, folder: bool = False) -> Path:
    """A fresh temp name beside ``path`` that :func:`sweep_stale_temps` recognises once its writer is gone."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp" + (".d" if folder else ""))


def check_output_path(path: str | Path, what: str = "output", folder: bool = False) -> Path:
    """Refuse (OutputError, one line) an output path that is a device, FIFO, socket or (for a file
    output) a folder, or whose parent folder is not writable; returns the path."""
    path = Path(path)
    if str(path) in ("", "."):
        raise OutputPathError(f"{what}: empty path")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputPathError(f"{what} {path}: {exc.strerror or exc}") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode) and not folder:
            raise OutputPathError(f"{what} {path}: is a folder (a file is written here)")
        if not stat.S_ISDIR(st.st_mode) and folder:
            raise OutputPathError(f"{what} {path}: exists and is not a folder")
        if not (stat.S_ISDIR(st.st_mode) or stat.S_ISREG(st.st_mode)):
            raise OutputPathError(f"{what} {path}: is not a regular file (a device, FIFO or socket); refusing to replace it")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {path}: folder {parent} is not writable")
    return path


def write_temp(path: str | Path, data: bytes) -> Path:
    """Write data to a fresh temp file beside path (fsynced, usual permissions); returns the temp path.
    The caller renames it into place (:func:`os.replace`) or removes it."""
    path = check_output_path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale_temps(path)
        tmp = temp_path(path)
        # 0o666: the kernel takes the umask off (the usual permissions), no process-wide umask toggled
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write bytes to path via a temp file in the same folder and a rename (never half-written; never
    onto a device, FIFO or folder: :class:`OutputError`)."""
    tmp = write_temp(path, data)
    try:
        check_output_path(path)  # nothing special appeared meanwhile
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class AtomicOutputs:
    """Several outputs that change together: ``with AtomicOutputs() as out: out.write(p, data);
    rrd = out.reserve(q)`` (a temp path for a writer that makes its own file). On a clean exit every
    temp is renamed onto its path; on an exception none of the paths changes and the temps go."""

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def __enter__(self) -> AtomicOutputs:
        return self

    def check(self, path: str | Path, what: str = "output") -> Path:
        """Refuse a bad output path now (before any long work)."""
        return check_output_path(path, what)

    def write(self, path: str | Path, data: bytes) -> None:
        """Stage data for path."""
        self._pending.append((write_temp(path, data), Path(path)))

    def reserve(self, path: str | Path) -> Path:
        """A temp path beside path for a writer that creates the file itself; renamed onto path on commit."""
        path = check_output_path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        sweep_stale_temps(path)
        tmp = temp_path(path)
        self._pending.append((tmp, path))
        return tmp

    def discard(self, path: str | Path) -> None:
        """Leave path as it was after all (its temp goes)."""
        keep = []
        for tmp, target in self._pending:
            if target == Path(path):
                tmp.unlink(missing_ok=True)
            else:
                keep.append((tmp, target))
        self._pending = keep

    def __exit__(self, kind: type | None, exc: BaseException | None, tb: object) -> None:
        try:
            if kind is None:
                for tmp, path in self._pending:
                    check_output_path(path)
                    if not tmp.exists():
                        raise OutputError(f"cannot write {path}: its writer made no file")
                for tmp, path in self._pending:
                    os.replace(tmp, path)
        finally:
            for tmp, _ in self._pending:
                tmp.unlink(missing_ok=True)
            self._pending.clear()


def _rename_exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: this file system cannot
        return False
    raise OSError(err, os.strerror(err), str(b))


def replace_dir(folder: str | Path, files: Iterable[tuple[str, bytes]], ours: re.Pattern[str]) -> int:
    """Make ``folder`` hold exactly ``files`` ((name, bytes) pairs, made one at a time), all at once: they are written into a
    temp folder beside it, which is then swapped with the old folder (atomically where the system
    can). A folder that holds anything whose name does not match ``ours`` is refused (OutputError),
    so nothing of the user's is ever deleted. On any failure the old folder stays as it was."""
    folder = check_output_path(folder, "output folder", folder=True)
    if folder.exists():
        foreign = sorted(e.name for e in os.scandir(folder) if not (ours.fullmatch(e.name) and e.is_file()))
        if foreign:
            raise OutputPathError(f"output folder {folder}: holds {foreign[0]!r}"
                              f"{f' and {len(foreign) - 1} more' if len(foreign) > 1 else ''}, which this export "
                              "did not write; choose a new or empty folder")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale_temps(folder)
        tmp = temp_path(folder, folder=True)
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"cannot write {folder}: {exc.strerror or exc}") from None
    try:
        count = 0
        for name, data in files:
            count += 1
            with open(tmp / name, "xb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        if not folder.exists():
            os.rename(tmp, folder)
        elif not _rename_exchange(tmp, folder):
            old = temp_path(folder, folder=True)
            os.rename(folder, old)
            os.rename(tmp, folder)
            tmp = old
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return count


def show_text(show: Show) -> str:
    """The show file text, validated by reading it back (ShowFileError if our reader would reject it)."""
    text = show_to_json(show)
    show_from_dict(json.loads(text))  # never write a file our reader would reject
    return text


def write_show(show: Show, path: str | Path) -> None:
    """Write the show file atomically (validating it first by reading its own dict back)."""
    write_atomic(path, show_text(show).encode("utf-8"))


# ----------------------------------------------------------------------------- reading


def _constant(name: str) -> float:
    """NaN/Infinity literals are parsed (as floats), so the validator refuses them naming their field."""
    return float({"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}[name])


def read_show(path: str | Path) -> Show:
    """Read and validate a show file; raises ShowFileError naming the bad field (or the file, when it
    cannot be read: missing, a folder, a device, unreadable, too big, not UTF-8)."""
    path = Path(path)
    where = str(path) if str(path) not in ("", ".") else "''"
    if str(path) == "":
        raise ShowFileError("''", "no show file given (empty path)")
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise ShowFileError(where, "is a folder, not a show file")
        if not stat.S_ISREG(st.st_mode):
            raise ShowFileError(where, "is not a regular file (a device, FIFO or socket)")
        if st.st_size > MAX_FILE_BYTES:
            raise ShowFileError(where, f"is {st.st_size} bytes; show files are at most {MAX_FILE_BYTES} bytes")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ShowFileError(where, "no such file") from None
    except OSError as exc:
        raise ShowFileError(where, f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ShowFileError(where, f"show files are at most {MAX_FILE_BYTES} bytes")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ShowFileError(where, "not UTF-8 text") from None
    try:
        return show_from_json(text)
    except ShowFileError as exc:
        if exc.field != "file":
            raise
        raise ShowFileError(where, exc.problem) from None  # the file by its name


def show_from_json(text: str) -> Show:
    """Parse and validate show-file text."""
    try:
        data = json.loads(text, parse_constant=_constant)
    except RecursionError:
        raise ShowFileError("file", "nested too deeply to be a show file") from None
    except ValueError as exc:  # JSONDecodeError is a ValueError (so is a number of > 4,300 digits)
        raise ShowFileError("file", f"not valid JSON ({str(exc)[:200]})") from None
    return show_from_dict(data)


def _number(v: Any, name: str, lo: float, hi: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ShowFileError(name, f"must be a number, got {type(v).__name__}")
    try:
        x = float(v)
    except OverflowError:
        raise ShowFileError(name, f"must be within [{lo:g}, {hi:g}], got an integer of {len(str(abs(v)))} digits") from None
    if not math.isfinite(x):
        raise ShowFileError(name, f"must be finite, got {x}")
    if not lo <= x <= hi:
        raise ShowFileError(name, f"must be within [{lo:g}, {hi:g}], got {x:g}")
    return x


def _get(d: Any, key: str, where: str, kind: type | tuple[type, ...], lo: float = -MAX_ABS_POS_M,
         hi: float = MAX_ABS_POS_M, max_len: int | None = None) -> Any:
    if not isinstance(d, dict):
        raise ShowFileError(where, "must be an object")
    name = f"{where}.{key}" if where else key
    if key not in d:
        raise ShowFileError(name, "missing")
    v = d[key]
    if kind is float:
        return _number(v, name, lo, hi)
    if kind is int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ShowFileError(name, f"must be an integer, got {type(v).__name__}")
        if not lo <= v <= hi:
            raise ShowFileError(name, f"must be within [{lo:g}, {hi:g}]"
                                + (f", got {v}" if abs(v) < 10**20 else f", got an integer of {len(str(abs(v)))} digits"))
        return v
    if not isinstance(v, kind):
        names = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise ShowFileError(name, f"must be {names}, got {type(v).__name__}")
    if isinstance(v, str) and max_len is not None and len(v) > max_len:
        raise ShowFileError(name, f"is {len(v)} characters long; at most {max_len}")
    return v


def _array(v: Any, name: str, cols: int | None, dtype: type = np.float64, limit: float = MAX_ABS_POS_M) -> np.ndarray:
    if not isinstance(v, list):
        raise ShowFileError(name, "must be an array")
    if len(v) > MAX_KEYFRAMES:
        raise ShowFileError(name, f"has {len(v)} rows; at most {MAX_KEYFRAMES}")
    for i, row in enumerate(v):
        items = row if cols is not None else [row]
        if cols is not None and (not isinstance(row, list) or len(row) != cols):
            raise ShowFileError(f"{name}[{i}]", f"must be an array of {cols} numbers")
        for x in items:
            if isinstance(x, bool) or not isinstance(x, int | float):
                raise ShowFileError(f"{name}[{i}]", "must hold finite numbers")
            if dtype is int and not isinstance(x, int):
                raise ShowFileError(f"{name}[{i}]", "must hold integers")
            if isinstance(x, int) and not -limit <= x <= limit:
                raise ShowFileError(f"{name}[{i}]", f"must hold numbers within ±{limit:g}")
    a: np.ndarray = np.asarray(v, dtype=dtype)
    a = a.reshape(-1, cols) if cols is not None else a.reshape(-1)
    if a.dtype.kind == "f":
        bad = ~np.isfinite(a) if cols is None else ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise ShowFileError(f"{name}[{int(np.argmax(bad))}]", "must hold finite numbers")
        big = np.abs(a) > limit if cols is None else (np.abs(a) > limit).any(axis=1)
        if big.any():
            raise ShowFileError(f"{name}[{int(np.argmax(big))}]", f"must hold numbers within ±{limit:g}")
    return a


def _times(v: Any, name: str) -> np.ndarray:
    t = _array(v, name, None, limit=MAX_TIME_S)
    if len(t) == 0:
        raise ShowFileError(name, "needs at least one time")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if len(bad):
        raise ShowFileError(name, f"times must be strictly increasing (index {int(bad[0]) + 1})")
    close = np.nonzero(np.diff(t) < MIN_STEP_S)[0]
    if len(close):  # a shorter segment's accelerations overflow (1 / h²), and no flight controller resolves it
        raise ShowFileError(name, f"times must be at least {MIN_STEP_S * 1e3:g} ms apart (index {int(close[0]) + 1})")
    if t[0] < 0:
        raise ShowFileError(name, "times must be >= 0")
    return t


def _plain(v: Any, name: str, depth: int = 0, budget: list[int] | None = None) -> None:
    """Free-form JSON (meta): finite numbers, bounded text, depth and size, so it round-trips."""
    budget = budget if budget is not None else [MAX_META_ITEMS]
    budget[0] -= 1
    if budget[0] < 0:
        raise ShowFileError(name, f"meta holds more than {MAX_META_ITEMS} values")
    if depth > MAX_META_DEPTH:
        raise ShowFileError(name, f"nested more than {MAX_META_DEPTH} levels deep")
    if v is None or isinstance(v, bool):
        return
    if isinstance(v, str):
        if len(v) > MAX_TEXT["meta"]:
            raise ShowFileError(name, f"is {len(v)} characters long; at most {MAX_TEXT['meta']}")
    elif isinstance(v, int):
        if abs(v) > 2**63:
            raise ShowFileError(name, "integer too large (at most 2**63)")
    elif isinstance(v, float):
        if not math.isfinite(v):
            raise ShowFileError(name, f"must be finite, got {v}")
    elif isinstance(v, list):
        for i, x in enumerate(v):
            _plain(x, f"{name}[{i}]", depth + 1, budget)
    elif isinstance(v, dict):
        for k, x in v.items():
            if len(k) > MAX_TEXT["meta"]:
                raise ShowFileError(name, f"has a key of {len(k)} characters; at most {MAX_TEXT['meta']}")
            _plain(x, f"{name}.{k}", depth + 1, budget)
    else:
        raise ShowFileError(name, f"not JSON data ({type(v).__name__})")


def _meta(d: Any) -> dict:
    meta = _get(d, "meta", "", dict)
    _plain(meta, "meta")
    seg = meta.get("segments_s")
    if seg is not None:
        if not isinstance(seg, dict):
            raise ShowFileError("meta.segments_s", f"must be an object of [start, end] pairs, got {type(seg).__name__}")
        for k, v in seg.items():
            pair = _array(v, f"meta.segments_s.{k}", None, limit=MAX_TIME_S)
            if len(pair) != 2 or pair[0] > pair[1] or pair[0] < 0:
                raise ShowFileError(f"meta.segments_s.{k}", "must be [start, end] seconds with 0 <= start <= end")
    aud = meta.get("audience_position_m")
    if aud is not None and len(_array(aud, "meta.audience_position_m", None)) != 3:
        raise ShowFileError("meta.audience_position_m", "must be 3 numbers")
    return meta


def _frame(d: Any) -> Frame:
    fr = _get(d, "frame", "", dict)
    if _get(fr, "type", "frame", str) != FRAME_TYPE_V1:
        raise ShowFileError("frame.type", f"must be {FRAME_TYPE_V1!r}, got {fr['type']!r}")
    heading = _get(fr, "heading_deg", "frame", float, -360.0, 360.0)
    origin = _get(fr, "origin", "frame", (dict, type(None)))
    if origin is None:
        return Frame(heading_deg=heading)
    return Frame(
        origin_lat_deg=_get(origin, "lat_deg", "frame.origin", float, -90.0, 90.0),
        origin_lon_deg=_get(origin, "lon_deg", "frame.origin", float, -180.0, 180.0),
        origin_alt_m=_get(origin, "alt_m", "frame.origin", float, -1_000.0, 100_000.0),
        heading_deg=heading,
    )


def _safety(d: Any) -> SafetyEnvelope:
    sd = _get(d, "safety", "", dict)
    values = {}
    for key in vars(SafetyEnvelope()):
        values[key] = _get(sd, key, "safety", float)  # its range is the envelope's own (below)
    try:
        return SafetyEnvelope(**values)
    except SettingError as exc:  # its fields' own ranges
        raise ShowFileError(f"safety.{exc.name}", exc.problem) from None


def _formation(fd: Any, where: str, n: int) -> Formation:
    rgb = _array(_get(fd, "colour_rgb", where, list), f"{where}.colour_rgb", None, int, limit=2**31)
    if len(rgb) != 3 or rgb.min() < 0 or rgb.max() > 255:
        raise ShowFileError(f"{where}.colour_rgb", "must be 3 integers in 0..255")
    contour = _array(_get(fd, "contour", where, list), f"{where}.contour", 2)
    if len(contour) != n:
        raise ShowFileError(f"{where}.contour", f"has {len(contour)} points, the show has {n} drones")
    t0 = _get(fd, "t_start_s", where, float, 0.0, MAX_TIME_S)
    t1 = _get(fd, "t_end_s", where, float, 0.0, MAX_TIME_S)
    if t1 < t0:
        raise ShowFileError(f"{where}.t_end_s", "must be >= t_start_s")
    return Formation(
        word=_get(fd, "word", where, str, max_len=MAX_TEXT["word"]),
        prompt=_get(fd, "prompt", where, str, max_len=MAX_TEXT["prompt"]),
        colour=_get(fd, "colour", where, str, max_len=MAX_TEXT["colour"]),
        colour_rgb=(int(rgb[0]), int(rgb[1]), int(rgb[2])),
        scorer=_get(fd, "scorer", where, str, max_len=MAX_TEXT["scorer"]),
        score=_get(fd, "score", where, float, -MAX_ABS_SCORE, MAX_ABS_SCORE),
        contour=contour,
        t_start_s=t0,
        t_end_s=t1,
    )


def _xyz(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:g}" for x in p) + ")"


def _drone(dd: Any, where: str, index: int) -> Drone:
    did = _get(dd, "id", where, int, 0, MAX_DRONES)
    if did != index:
        raise ShowFileError(f"{where}.id", f"must be {index} (drones are listed in id order)")
    home = _array(_get(dd, "home_m", where, list), f"{where}.home_m", None)
    if len(home) != 3:
        raise ShowFileError(f"{where}.home_m", "must be 3 numbers")
    tw = f"{where}.trajectory"
    td = _get(dd, "trajectory", where, dict)
    if _get(td, "interpolation", tw, str) != INTERPOLATION_V1:
        raise ShowFileError(f"{tw}.interpolation", f"must be {INTERPOLATION_V1!r}")
    t = _times(_get(td, "t_s", tw, list), f"{tw}.t_s")
    pos = _array(_get(td, "pos_m", tw, list), f"{tw}.pos_m", 3)
    vel = _array(_get(td, "vel_m_s", tw, list), f"{tw}.vel_m_s", 3, limit=MAX_ABS_VEL_M_S)
    for name, a in (("pos_m", pos), ("vel_m_s", vel)):
        if len(a) != len(t):
            raise ShowFileError(f"{tw}.{name}", f"has {len(a)} rows, t_s has {len(t)}")
    if abs(home[2]) > HOME_TOLERANCE_M:
        raise ShowFileError(f"{where}.home_m", f"z must be 0 (the takeoff spot on the ground), got {home[2]:g}")
    off = float(np.hypot(*(pos[0, :2] - home[:2])))
    if off > HOME_TOLERANCE_M:
        raise ShowFileError(f"{where}.home_m", f"must lie under the trajectory's first position "
                            f"{_xyz(pos[0])}; it is {off:.3g} m away horizontally")
    lw = f"{where}.lights"
    ld = _get(dd, "lights", where, dict)
    lt = _times(_get(ld, "t_s", lw, list), f"{lw}.t_s")
    rgb = _array(_get(ld, "rgb", lw, list), f"{lw}.rgb", 3, int, limit=2**31)
    if len(rgb) != len(lt):
        raise ShowFileError(f"{lw}.rgb", f"has {len(rgb)} rows, t_s has {len(lt)}")
    if rgb.min() < 0 or rgb.max() > 255:
        raise ShowFileError(f"{lw}.rgb", "values must be in 0..255")
    fade = _get(ld, "fade", lw, list)
    if len(fade) != len(lt) or not all(isinstance(x, bool) for x in fade):
        raise ShowFileError(f"{lw}.fade", f"must be {len(lt)} booleans")
    return Drone(
        id=did,
        home_m=(float(home[0]), float(home[1]), float(home[2])),
        trajectory=Trajectory(t, pos, vel),
        lights=LightProgram(lt, rgb, np.asarray(fade, dtype=bool)),
    )


def show_from_dict(d: Any) -> Show:
    """Validate a show dict (as parsed from JSON) and build the Show."""
    if not isinstance(d, dict):
        raise ShowFileError("file", "top level must be a JSON object")
    fmt = _get(d, "format", "", str)
    if fmt != FORMAT_ID:
        raise UnsupportedVersionError("format", f"unknown format {fmt!r} (expected {FORMAT_ID!r})")
    version = _get(d, "version", "", int, -(2**31), 2**31)
    if version not in SUPPORTED_VERSIONS:
        raise UnsupportedVersionError(
            "version", f"unsupported version {version} (this reader knows {list(SUPPORTED_VERSIONS)})"
        )
    units = _get(d, "units", "", dict)
    if units != UNITS_V1:
        raise ShowFileError("units", f"must be {UNITS_V1}")
    frame = _frame(d)
    safety = _safety(d)
    title = _get(d, "title", "", str, max_len=MAX_TEXT["title"])
    meta = _meta(d)
    n = _get(d, "drone_count", "", int, 1, MAX_DRONES)
    drones_raw = _get(d, "drones", "", list)
    if len(drones_raw) != n:
        raise ShowFileError("drones", f"lists {len(drones_raw)} drones, drone_count says {n}")
    drones = tuple(_drone(dd, f"drones[{i}]", i) for i, dd in enumerate(drones_raw))
    formations = tuple(
        _formation(fd, f"formations[{i}]", n) for i, fd in enumerate(_get(d, "formations", "", list))
    )
    show = Show(drones=drones, formations=formations, safety=safety, frame=frame, title=title, meta=meta)
    duration = _get(d, "duration_s", "", float, 0.0, MAX_TIME_S)
    if abs(duration - show.duration_s) > 1e-9 * max(1.0, duration):
        raise ShowFileError("duration_s", f"is {duration}, the keyframes end at {show.duration_s}")
    return show
