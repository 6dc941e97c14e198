"""pymavlink as a ground station on one vehicle's GCS link of `stencil-sim run` (never the mesh), or
on a MAVLink router's port: waits to see the daemon (component 191) through the autopilot or the
router, sends "rigid" (MAV_CMD_USER_1, param1 1) to it (also when it never saw it), waits 10 s
for its COMMAND_ACK and then for its HEARTBEAT to report rigid (custom_mode bit 0). Notes the
autopilot's own HEARTBEAT (component 1) when it hears one. Prints one JSON line (with "error"
when something never came); the Rust test judges it.

Usage: pymavlink_gcs.py PORT SYSID [COMPANION_WAIT_S (default 20)]"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

port = int(sys.argv[1])
sysid = int(sys.argv[2])
companion_wait_s = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
COMPANION = 191
m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
out = {}


def fail(msg):
    print(json.dumps({"error": msg, **out}))
    sys.exit(1)


def beat():
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def companion_beat(timeout):
    end = time.time() + timeout
    last = 0.0
    while time.time() < end:
        if time.time() - last > 0.5:
            beat()
            last = time.time()
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        if hb is not None and hb.get_srcSystem() == sysid and hb.get_srcComponent() == 1:
            out["autopilot_type"] = hb.type
        if hb is not None and hb.get_srcSystem() == sysid and hb.get_srcComponent() == COMPANION:
            return hb
    return None


hb = companion_beat(companion_wait_s)
if hb is not None:
    out["companion_type"] = hb.type
    out["rigid_before"] = hb.custom_mode & 1

# Sent even when the companion was never heard: whether a command sent blind arrives (an ack
# comes back) is what a router test asks.
m.mav.command_long_send(sysid, COMPANION, mavutil.mavlink.MAV_CMD_USER_1, 0, 1, 0, 0, 0, 0, 0, 0)
end = time.time() + 10
while time.time() < end:
    a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
    if a is not None and a.command == mavutil.mavlink.MAV_CMD_USER_1:
        out["ack_result"] = a.result
        out["ack_from"] = [a.get_srcSystem(), a.get_srcComponent()]
        break
if hb is None:
    fail("no HEARTBEAT from the companion")
if "ack_result" not in out:
    fail("no COMMAND_ACK for MAV_CMD_USER_1")

end = time.time() + 10
while time.time() < end:
    hb = companion_beat(1)
    if hb is not None and hb.custom_mode & 1:
        out["rigid_after"] = 1
        break
else:
    fail("the companion's HEARTBEAT never reported rigid")
print(json.dumps(out))
