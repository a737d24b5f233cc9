"""Interop: MAVSDK-Python 4.x (a real client nobody here wrote) flies a SITL vehicle run by ``clipswarm sitl``."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time

from tests.sitl.conftest import free_port

SPEEDUP = 2.0


async def _wait(pred, timeout_s: float, poll_s: float = 0.2):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = await pred()
        if value:
            return value
        await asyncio.sleep(poll_s)
    return await pred()


async def _fly(port: int) -> dict:
    from mavsdk import ComponentType, Configuration
    from mavsdk.asyncio import Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    seen: dict = {}
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as m:
        await m.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = await m.first_autopilot(15.0)
        assert system is not None, "MAVSDK found no autopilot"
        seen["autopilot"] = (await system.autopilot_type()).name
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        assert await _wait(lambda: _health_ok(tel), 10.0)
        seen["battery"] = (await tel.battery()).remaining_percent
        seen["armed0"] = await tel.armed()
        seen["home"] = await tel.position()
        await act.arm()
        seen["armed1"] = await _wait(tel.armed, 5.0)
        await act.takeoff()
        seen["takeoff_alt"] = await act.get_takeoff_altitude()

        async def high():
            return (await tel.position()).relative_altitude_m > seen["takeoff_alt"] - 0.3

        seen["climbed"] = await _wait(high, 20.0)
        seen["in_air"] = await tel.in_air()
        seen["mode_flying"] = (await tel.flight_mode()).name
        # move 1: offboard position setpoints (streamed by MAVSDK as SET_POSITION_TARGET_LOCAL_NED)
        await off.set_position_ned(PositionNedYaw(6.0, -3.0, -4.0, 0.0))
        await off.start()

        async def there():
            p = (await tel.position_velocity_ned()).position
            return abs(p.north_m - 6.0) < 0.4 and abs(p.east_m + 3.0) < 0.4 and abs(p.down_m + 4.0) < 0.4

        seen["offboard_reached"] = await _wait(there, 20.0)
        await off.stop()
        # move 2: goto a global position (MAV_CMD_DO_REPOSITION)
        here = await tel.position()
        await act.goto_location(here.latitude_deg - 0.00005, here.longitude_deg, here.absolute_altitude_m, 0.0)

        async def south():
            return (await tel.position_velocity_ned()).position.north_m < 6.0 - 4.5

        seen["goto_reached"] = await _wait(south, 20.0)
        await act.land()

        async def disarmed():
            # HEARTBEAT and EXTENDED_SYS_STATE both come at 1 Hz: wait for both to tell
            return not await tel.armed() and (await tel.landed_state()).name == "ON_GROUND"

        seen["disarmed"] = await _wait(disarmed, 40.0)
        seen["landed_state"] = (await tel.landed_state()).name
    return seen


async def _health_ok(tel) -> bool:
    h = await tel.health()
    return h.is_global_position_ok and h.is_home_position_ok and h.is_armable


def test_mavsdk_connects_arms_takes_off_moves_and_lands(tmp_path):
    port = free_port()
    log = open(tmp_path / "sitl.log", "w")  # noqa: SIM115 - closed below, after the process
    proc = subprocess.Popen(
        [sys.executable, "-c", "import sys; from clipswarm.cli import main; sys.exit(main())", "sitl", "--drones", "1", "--base-port", str(port),
         "--speedup", str(SPEEDUP), "--telemetry-hz", "20"],
        stdout=log, stderr=subprocess.STDOUT,
    )
    try:
        seen = asyncio.run(asyncio.wait_for(_fly(port), 150.0))
    finally:
        proc.terminate()
        rc = proc.wait(15)
        log.close()
    out = (tmp_path / "sitl.log").read_text()
    assert rc == 0 and "stopped (signal 15)" in out, out
    assert seen["autopilot"] == "ARDUPILOT"
    assert seen["battery"] > 95 and seen["armed0"] is False and seen["armed1"] is True
    assert seen["climbed"] and seen["in_air"] is True
    assert seen["offboard_reached"], seen
    assert seen["goto_reached"], seen
    assert seen["disarmed"] and seen["landed_state"] == "ON_GROUND", seen
