"""MAVSDK-Python (mavsdk_grpc, with its bundled mavsdk_server) against `stencil-sim run`: connect,
telemetry, arm, take off, offboard with set_acceleration_ned, land. Prints one JSON line."""
import asyncio
import json
import sys

from mavsdk_grpc import System
from mavsdk_grpc.offboard import AccelerationNed

udp_port, grpc_port = int(sys.argv[1]), int(sys.argv[2])


async def main():
    out = {}
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            out["connected"] = True
            break
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            out["health_ok"] = True
            break
    async for pos in drone.telemetry.position():
        out["lat"] = pos.latitude_deg
        break
    await drone.action.arm()
    out["armed"] = True
    await drone.action.set_takeoff_altitude(3.0)
    await drone.action.takeoff()
    async for pos in drone.telemetry.position():
        if pos.relative_altitude_m > 2.7:
            out["took_off"] = pos.relative_altitude_m
            break
    await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
    await drone.offboard.start()
    out["offboard"] = True
    await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 1.0, 0.0))
    await asyncio.sleep(3.0)
    await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
    async for pv in drone.telemetry.position_velocity_ned():
        out["east_m"] = pv.position.east_m
        out["east_m_s"] = pv.velocity.east_m_s
        break
    await drone.offboard.stop()
    await drone.action.land()
    async for in_air in drone.telemetry.in_air():
        if not in_air:
            out["landed"] = True
            break
    print(json.dumps(out))


asyncio.run(asyncio.wait_for(main(), timeout=80))
