"""Starting a Rerun viewer for a live recording, with deadlines: never hang, fail with one line.

:func:`start_viewer` runs the viewer shipped with the rerun-sdk wheel (not only one on PATH), waits
until it listens, and raises :class:`ViewerError` within ``timeout_s`` when it cannot start (no
display, no executable, it died); :func:`serve_web` serves a browser viewer instead.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from .errors import ShowError
from .flags import bounded, validate
from .rerunkit import viewer_executable


class ViewerError(ShowError):
    """No Rerun viewer could be started or reached (one line, for the CLI)."""


@dataclass(frozen=True)
class ViewerConfig:
    """How ``clipswarm review`` reaches a viewer."""

    port: int = bounded(9876, ge=1, le=65535)
    """Port of the native viewer's gRPC server (an already running viewer on it is reused)."""
    web_port: int = bounded(9090, ge=1, le=65535)
    """HTTP port of the browser viewer (--web); its gRPC server uses --port."""
    spawn_timeout_s: float = bounded(8.0, gt=0, le=120, unit="s")
    """Give up when the viewer does not listen within this time."""
    flush_timeout_s: float = bounded(20.0, gt=0, le=600, unit="s")
    """Give up when the recording has not reached the viewer within this time."""

    def __post_init__(self) -> None:
        validate(self)


def no_display_reason() -> str | None:
    """Why a native window cannot open here (Linux/BSD without X11 or Wayland), or None."""
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("WAYLAND_SOCKET")):
            return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def _listening(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.2):
            return True
    except OSError:
        return False


@dataclass
class Viewer:
    """A viewer reached on ``url``; ``process`` is None when an already running one was reused."""

    url: str
    process: subprocess.Popen | None
    log_path: str | None

    def died(self) -> str | None:
        """None while the viewer runs (or was not ours); else why it stopped (its last log line)."""
        if self.process is None or self.process.poll() is None:
            return None
        return f"the Rerun viewer exited with code {self.process.returncode}{_last_line(self.log_path)}"


def _last_line(path: str | None) -> str:
    if not path:
        return ""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            lines = [ln.strip() for ln in fh.read().splitlines() if ln.strip()]
    except OSError:
        return ""
    return f": {lines[-1][:200]}" if lines else ""


def start_viewer(cfg: ViewerConfig) -> Viewer:
    """A native viewer listening on ``cfg.port``: reused when one already listens, else started
    (detached, so it outlives this command) and waited for; ViewerError within spawn_timeout_s."""
    url = f"rerun+http://127.0.0.1:{cfg.port}/proxy"
    if _listening(cfg.port):
        return Viewer(url, None, None)
    reason = no_display_reason()
    if reason:
        raise ViewerError(f"cannot open the Rerun viewer: {reason}; use --web for a browser viewer or --save FILE.rrd")
    exe = viewer_executable()
    if exe is None:
        raise ViewerError("cannot find the Rerun viewer (rerun_cli/rerun of the rerun-sdk package, or rerun on PATH)")
    log = tempfile.NamedTemporaryFile(prefix="clipswarm-viewer-", suffix=".log", delete=False)
    try:
        proc = subprocess.Popen([exe, "--port", str(cfg.port), "--hide-welcome-screen"], stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                env=dict(os.environ, RERUN_APP_ONLY="true"))
    except OSError as exc:
        raise ViewerError(f"cannot start the Rerun viewer {exe}: {exc.strerror or exc}") from None
    finally:
        log.close()
    viewer = Viewer(url, proc, log.name)
    end = time.monotonic() + cfg.spawn_timeout_s
    while not _listening(cfg.port):
        why = viewer.died()
        if why:
            raise ViewerError(why)
        if time.monotonic() > end:
            proc.kill()
            raise ViewerError(f"the Rerun viewer did not listen on port {cfg.port} within {cfg.spawn_timeout_s:g} s")
        time.sleep(0.05)
    time.sleep(0.3)  # a viewer that cannot open its window dies right after binding its port
    why = viewer.died()
    if why:
        raise ViewerError(why)
    return viewer


def serve_web(stream, cfg: ViewerConfig, open_browser: bool) -> str:
    """Serve ``stream`` over gRPC on cfg.port and a browser viewer on cfg.web_port; the viewer's URL."""
    import rerun as rr

    for port in (cfg.port, cfg.web_port):
        if _listening(port):
            raise ViewerError(f"port {port} is already in use (choose another with --port / --web-port)")
    try:
        grpc_url = stream.serve_grpc(grpc_port=cfg.port)
        rr.serve_web_viewer(web_port=cfg.web_port, open_browser=open_browser, connect_to=grpc_url)
    except Exception as exc:  # noqa: BLE001 - one line for the CLI
        raise ViewerError(f"cannot serve the web viewer: {str(exc)[:200]}") from None
    return f"http://127.0.0.1:{cfg.web_port}/?url={grpc_url}"
