"""Slow end-to-end: 30 vehicles from ``clipswarm sitl`` flown through takeoff, a formation and landing
by one GCS socket (real processes, real UDP). Run with ``pytest -m slow tests/sitl``."""

from __future__ import annotations

import math
import signal
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.sitl.conftest import Gcs, free_port
from tests.sitl.test_sitl_fleet import Run

N = 30
SPEEDUP = 3.0
POS_VEL = 0b110111000000


def _to(g: Gcs, port: int) -> None:
    g.addr = g.mav.file.addr = ("127.0.0.1", port)


@pytest.mark.slow
def test_thirty_vehicles_take_off_fly_a_ring_and_land(tmp_path):
    base = free_port(N)
    # streams at boot (like ArduPilot with SRn_ rates set): this GCS socket never asks for them
    run = Run(tmp_path, "--drones", str(N), "--base-port", str(base), "--speedup", str(SPEEDUP), "--lockstep",
              "--telemetry-hz", "10")
    g = Gcs(base)
    try:
        run.wait_for("vehicles on udp")
        for i in range(N):
            _to(g, base + i)
            g.hello()
            g.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, target=i + 1)
            g.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=i + 1)
            g.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 6.0, target=i + 1)
        end = time.monotonic() + 8.0 / SPEEDUP
        while time.monotonic() < end:
            g.log.extend(g.drain())
            time.sleep(0.02)
        # a ring of radius 12 m around the grid's centre, 8 m up, every drone with its own colour
        cols = math.ceil(math.sqrt(N))
        homes = [((i // cols) * 3.0, (i % cols) * 3.0) for i in range(N)]
        cn, ce = sum(h[0] for h in homes) / N, sum(h[1] for h in homes) / N
        goals = [(cn + 12 * math.cos(2 * math.pi * i / N), ce + 12 * math.sin(2 * math.pi * i / N)) for i in range(N)]
        end = time.monotonic() + 14.0 / SPEEDUP
        while time.monotonic() < end:
            for i, (gn, ge) in enumerate(goals):
                _to(g, base + i)
                g.mav.set_position_target_local_ned_send(0, i + 1, 1, 1, POS_VEL, gn - homes[i][0], ge - homes[i][1],
                                                         -8.0, 0, 0, 0, 0, 0, 0, 0, 0)
                g.mav.led_control_send(i + 1, 1, 0, 0, 3, [(37 * i) % 256, 200, 255 - i] + [0] * 21)
            g.log.extend(g.drain())
            time.sleep(0.1 / SPEEDUP)
        last = {}
        for m in g.log:
            if m.get_type() == "LOCAL_POSITION_NED":
                last[m.get_srcSystem()] = m
        assert len(last) == N
        for i, (gn, ge) in enumerate(goals):
            m = last[i + 1]
            err = math.dist((m.x + homes[i][0], m.y + homes[i][1], m.z), (gn, ge, -8.0))
            assert err < 0.5, (i + 1, err)
        for i in range(N):
            _to(g, base + i)
            g.command(mavlink.MAV_CMD_NAV_LAND, target=i + 1)
        g.log.clear()
        armed: dict[int, bool] = {}
        end = time.monotonic() + 30.0 / SPEEDUP  # 8 m at 0.5 m/s + 1 s on the ground, with margin
        while time.monotonic() < end and not (len(armed) == N and not any(armed.values())):
            new = g.drain()
            g.log.extend(new)
            armed.update({m.get_srcSystem(): bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                          for m in new if m.get_type() == "HEARTBEAT"})
            time.sleep(0.02)
        assert len(armed) == N and not any(armed.values()), armed
        assert not any(m.system_status == mavlink.MAV_STATE_EMERGENCY for m in g.log if m.get_type() == "HEARTBEAT")
    finally:
        g.close()
        rc = run.stop(signal.SIGINT)
    assert rc == 0 and "0 vehicle(s) out" in run.output(), run.output()
