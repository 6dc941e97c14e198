"""pymavlink against `stencil-sim run` (PX4 flavour): heartbeat, arm, take-off, acceleration
setpoints in OFFBOARD, offboard-loss fallback. Prints one JSON line with what it saw; the Rust test
judges the flight from the simulator's ground truth."""
import json
import math
import sys
import time

from pymavlink import mavutil

port = int(sys.argv[1])
ACC = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
OFFBOARD_S = float(sys.argv[3]) if len(sys.argv) > 3 else 4.0
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
out = {}


def fail(msg):
    print(json.dumps({"error": msg, **out}))
    sys.exit(1)


hb = m.wait_heartbeat(timeout=10)
if hb is None:
    fail("no heartbeat")
out["autopilot"] = hb.autopilot
out["type"] = hb.type
out["sysid"] = m.target_system
m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def ack(cmd, timeout=3):
    end = time.time() + timeout
    while time.time() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if a is not None and a.command == cmd:
            return a.result
    fail(f"no ack for {cmd}")


def command(cmd, *p):
    p = list(p) + [0.0] * (7 - len(p))
    m.mav.command_long_send(m.target_system, 1, cmd, 0, *p)
    return ack(cmd)


# Wait for the estimate (SYS_STATUS GPS healthy), then arm.
end = time.time() + 10
while time.time() < end:
    s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=0.5)
    if s is not None and s.onboard_control_sensors_health & mavutil.mavlink.MAV_SYS_STATUS_SENSOR_GPS:
        break
else:
    fail("never ready")
out["arm"] = command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
out["armed"] = bool(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

out["takeoff"] = command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7))
end = time.time() + 15
while time.time() < end:
    p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.5)
    if p is not None and p.z < -2.35:
        break
else:
    fail("take-off did not reach 2.35 m")
time.sleep(1.0)

# x/y acceleration with altitude held; yaw ignored.
MASK = 0b011 | (0b111 << 3) | (1 << 8) | 1024 | 2048
last_t = [0.0]


def setpoint(ax):
    m.mav.set_position_target_local_ned_send(0, m.target_system, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                             MASK, 0, 0, -2.5, 0, 0, 0, ax, 0.0, 0, 0, 0)


def pump(seconds, ax):
    end = time.time() + seconds
    while time.time() < end:
        setpoint(ax)
        t1 = time.time() + 0.05
        while time.time() < t1:
            p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.01)
            if p is not None:
                last_t[0] = max(last_t[0], p.time_boot_ms / 1000.0)


pump(0.5, 0.0)
out["offboard"] = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 6, 0)
pump(OFFBOARD_S, ACC)
# Hover in place again briefly, then stop streaming.
out["t_last_setpoint"] = last_t[0]
end = time.time() + 4
mode = None
while time.time() < end:
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
    names = {(4 << 16) | (3 << 24): "AUTO.LOITER", (4 << 16) | (5 << 24): "AUTO.RTL"}
    if hb is not None and hb.custom_mode in names:
        mode = names[hb.custom_mode]
        break
out["fallback"] = mode
print(json.dumps(out))
