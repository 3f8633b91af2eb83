"""Writes a telemetry log as MAVProxy and QGroundControl do (.tlog: each MAVLink 2 frame after
its 8-byte big-endian receive time in µs) of a vehicle at rest — HEARTBEAT at 1 Hz, HIGHRES_IMU
at 50 Hz, ATTITUDE and SYS_STATUS — with pymavlink, then reads it back with pymavlink and prints
its counts per message type as one JSON line.

    mavlink_tlog.py PATH SECONDS
"""

import json
import os
import struct
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink


def write(path, seconds):
    with open(path, "wb") as f:
        link = mav.MAVLink(f, srcSystem=1, srcComponent=1)
        start_us = 1_734_000_000_000_000
        for tick in range(int(seconds * 50)):
            t_us = start_us + tick * 20_000
            msgs = []
            if tick % 50 == 0:
                msgs.append(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                          mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, mav.MAV_STATE_STANDBY, 3))
            msgs += [mav.MAVLink_highres_imu_message(tick * 20_000, 0.0, 0.0, -9.80665, 0.0, 0.0, 0.0,
                                                    0.2, 0.0, 0.4, 1013.0, 0.0, 0.0, 25.0, 0x1FFF)]
            if tick % 5 == 0:
                msgs.append(mav.MAVLink_attitude_message(tick * 20, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0))
                msgs.append(mav.MAVLink_sys_status_message(0, 0, 0, 100, 16000, 1000, 87, 0, 0, 0, 0, 0, 0))
            for m in msgs:
                f.write(struct.pack(">Q", t_us) + m.pack(link))


def count(path):
    log = mavutil.mavlink_connection(path, dialect="ardupilotmega")
    counts = {}
    while True:
        m = log.recv_match()
        if m is None:
            return counts
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1


if __name__ == "__main__":
    write(sys.argv[1], float(sys.argv[2]))
    print(json.dumps(count(sys.argv[1]), sort_keys=True), flush=True)
