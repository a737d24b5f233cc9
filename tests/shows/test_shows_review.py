"""The review recording read back with Rerun's own reader (layout, entities, timelines, colours), and
``clipswarm review`` reaching a viewer: the wheel's viewer found, --web served, no display -> exit 1."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from shows.cli import review_main
from shows.io import write_show
from shows.rerunkit import UNLIT_RGB, display_colours, viewer_executable
from shows.review import closest_pair_series
from tests.rrdread import read_rrd, rgba

from .showfactory import golden_show

NS = 1_000_000_000


@pytest.fixture
def review_rrd(tmp_path: Path) -> Path:
    show = tmp_path / "show.json"
    write_show(golden_show(), show)
    rrd = tmp_path / "review.rrd"
    assert review_main([str(show), "--save", str(rrd), "--dt-s", "0.5"]) == 0
    return rrd


def test_review_layout_is_in_the_recording(review_rrd: Path) -> None:
    r = read_rrd(review_rrd)
    views = {(v["class"], v["origin"]) for v in r.views}
    assert views == {("3D", "show"), ("2D", "formation"), ("TextLog", "timeline"),
                     ("TimeSeries", "safety/separation"), ("TimeSeries", "safety/speed")}
    assert r.time_panel_timeline == "show_time"
    assert any(e.endswith("/EyeControls3D") for e in r.blueprint_entities)  # the camera from the audience


def test_review_entities_and_timelines(review_rrd: Path) -> None:
    r = read_rrd(review_rrd)
    assert {"/show/drones", "/show/trails", "/show/ground", "/show/homes", "/formation/image", "/formation/word",
            "/timeline/formations", "/safety/separation/closest_pair_m", "/safety/speed/horizontal_m_s"} <= r.entities
    # no image anywhere under the 3D space root (the "2D visualizers require a pinhole ancestor" error)
    assert not [e for e in r.entities if e.startswith("/show") and r.rows(e, "Image:buffer", "show_time")]
    for e in r.entities - {"/__properties"}:
        assert r.timelines(e) <= {"show_time"}, e
    assert len(r.rows("/show/drones", "Points3D:positions", "show_time")) == 61  # 30 s every 0.5 s, inclusive
    assert r.static_value("/show/homes", "Points3D:positions") is not None


def test_the_formation_panel_shows_the_formation_that_is_on(review_rrd: Path) -> None:
    r = read_rrd(review_rrd)
    f = golden_show().formations[0]
    assert [t for t, _ in r.rows("/formation/image", "Image:buffer", "show_time")] == [round(f.t_start_s * NS)]
    assert [t for t, _ in r.rows("/formation", "Clear:is_recursive", "show_time")] == [round(f.t_end_s * NS)]
    assert r.rows("/formation/word", "Points2D:labels", "show_time")[0][1] == ["heart: A red heart shape"]
    log = [v[0] for _, v in r.rows("/timeline/formations", "TextLog:text", "show_time")]
    assert log.index("heart on: A red heart shape (score 0.3125, openclip:local-dir:tiny)") < log.index("heart off")


def test_drones_are_drawn_in_their_exact_light_colours_unlit_ones_grey(review_rrd: Path) -> None:
    r = read_rrd(review_rrd)
    rows = dict(r.rows("/show/drones", "Points3D:colors", "show_time"))
    show = golden_show()
    assert (rgba(rows[0]) == UNLIT_RGB).all()  # black at t = 0: grey, visible, not (40, 40, 40)
    assert (rgba(rows[18 * NS]) == (255, 0, 0)).all()  # red from 14.5 s to 22 s: untinted
    for t_ns, packed in rows.items():
        want = display_colours(np.clip(show.sample_colours(np.array([t_ns / NS])), 0, 255)[:, 0])
        assert (rgba(packed) == want).all(), t_ns
    assert r.rows("/show/drones", "Points3D:labels", "show_time")[0][1] == ["1", "2", "3"]  # system ids


def test_closest_pair_series_matches_brute_force() -> None:
    from scipy.spatial.distance import pdist, squareform

    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 20, (12, 5, 3))
    pos[:4, :, 2] = rng.uniform(0, 2, (4, 5))  # four drones low: pairs of them are exempt
    got = closest_pair_series(pos, 2.5)
    for k in range(5):
        d = squareform(pdist(pos[:, k]))
        low = pos[:, k, 2] < 2.5
        d[np.ix_(low, low)] = np.inf
        np.fill_diagonal(d, np.inf)
        assert got[k] == pytest.approx(d.min())


def test_the_viewer_shipped_with_rerun_sdk_is_found_without_path(monkeypatch) -> None:
    monkeypatch.setenv("PATH", "")
    monkeypatch.delenv("RERUN_CLI_PATH", raising=False)
    exe = viewer_executable()
    assert exe is not None and Path(exe).parent.name == "rerun_cli" and os.access(exe, os.X_OK)


def _review(args: list[str], env: dict, timeout: float = 10.0) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "clipswarm", "review", *args], env=env, capture_output=True,
                         text=True, timeout=timeout)
    return out, time.monotonic() - t0


@pytest.mark.parametrize("display", [None, ":97"])
def test_no_display_fails_within_10_s_with_one_line(tmp_path: Path, display: str | None) -> None:
    show = tmp_path / "show.json"
    write_show(golden_show(), show)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")}
    if display:  # a display that does not exist: the real viewer starts and dies
        env["DISPLAY"] = display
    out, took = _review([str(show), "--port", "19897"], env)
    assert out.returncode == 1 and took < 10.0
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("clipswarm review: "), out.stderr
    assert ("no display" in lines[0]) if display is None else ("viewer exited" in lines[0])


def test_web_serves_a_browser_viewer_until_ctrl_c(tmp_path: Path) -> None:
    show = tmp_path / "show.json"
    write_show(golden_show(), show)
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}  # no browser is opened without a display
    # the child's Ctrl-C as a user's terminal has it, even where the tests were started with SIGINT
    # ignored (a background job of a non-interactive shell), which the child would inherit
    p = subprocess.Popen([sys.executable, "-m", "clipswarm", "review", str(show), "--web", "--port", "19898",
                          "--web-port", "19899"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        line = p.stdout.readline()
        assert "serving the Rerun web viewer at http://127.0.0.1:19899/" in line, line + p.stderr.read()
        with urllib.request.urlopen("http://127.0.0.1:19899/", timeout=5) as resp:
            assert resp.status == 200 and b"<html" in resp.read(2000).lower()
        p.send_signal(signal.SIGINT)
        p.communicate(timeout=10)
        assert p.returncode == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()


def test_a_filled_formation_image_is_dots_only() -> None:
    """A solid fill's points are not one contour: its image draws the drones, no polygon through them."""
    from shows.model import Formation
    from shows.review import contour_image

    f = Formation(word="x", prompt="", colour="red", colour_rgb=(255, 0, 0), scorer="", score=0.0,
                  contour=np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]]), t_start_s=0.0, t_end_s=1.0)
    lit_outline = int((contour_image(f)[..., 0] > 0).sum())
    lit_dots = int((contour_image(f, outline=False)[..., 0] > 0).sum())
    assert lit_dots < lit_outline / 3  # three dots against three dots plus three long edges
    mid = (int(0.9 * 159), int(0.5 * 159))  # the middle of the bottom edge
    assert contour_image(f)[mid][0] > 0 and contour_image(f, outline=False)[mid][0] == 0
