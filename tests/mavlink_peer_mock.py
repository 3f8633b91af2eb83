#!/usr/bin/env python3
"""mavlink_peer_mock: a stand-in autopilot for the mavlink operator's tests, written with
pymavlink (2.4.50), never with the Rust crate it tests: what the operator sends is decoded here
by an independent MAVLink implementation.

It is a real MAVLink 2 peer (ardupilotmega dialect) for one quadrotor flown either as ArduPilot
Copter or as PX4:
- HEARTBEAT with the autopilot's real custom_mode values (ArduPilot STABILIZE 0, GUIDED 4,
  LAND 9; PX4 main mode << 16 | sub mode << 24: POSCTL 3, OFFBOARD 6, AUTO.LAND 4/6,
  AUTO.LOITER 4/3) and the armed flag;
- COMMAND_LONG answered with COMMAND_ACK: DO_SET_MODE, COMPONENT_ARM_DISARM, NAV_TAKEOFF,
  NAV_LAND, DO_FLIGHTTERMINATION, SET_MESSAGE_INTERVAL (which sets its streams' rates);
- PARAM_REQUEST_READ answered with PARAM_VALUE (GUID_TIMEOUT or COM_OF_LOSS_T);
- SET_POSITION_TARGET_LOCAL_NED velocity setpoints (BODY_NED, relative to the heading) flown by
  a first-order vehicle (time constant 0.2 s), with the autopilot's documented command-loss
  behaviour: ArduPilot GUIDED stops after GUID_TIMEOUT (3 s) without a setpoint; PX4 leaves
  OFFBOARD for AUTO.LOITER after COM_OF_LOSS_T (1 s); PX4 refuses OFFBOARD with no setpoints
  streaming; on request (--takeover-after) an RC pilot switching to LOITER mid-flight;
- streams EXTENDED_SYS_STATE, SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED, HIGHRES_IMU (FRD).

Every message it receives is printed as one JSON line ({"rx": NAME, ...decoded fields}), and
every change of its own ({"event": ...}), so a test reads what the operator sent, in order.

    mavlink_peer_mock.py --url udpout:127.0.0.1:14550 --autopilot ardupilot
"""

import argparse
import json
import math
import os
import select
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mav = mavutil.mavlink
TAU_S = 0.2
LAND_SPEED_M_S = 0.5
TAKEOFF_SPEED_M_S = 1.0
STEP_S = 0.01

AP_STABILIZE, AP_GUIDED, AP_LOITER, AP_LAND = 0, 4, 5, 9
PX4_POSCTL, PX4_OFFBOARD = 3 << 16, 6 << 16
PX4_LAND, PX4_LOITER = (4 << 16) | (6 << 24), (4 << 16) | (3 << 24)


def say(**fields):
    # NaN (NAV_TAKEOFF's "keep the heading" yaw) is not JSON: spelled as a string.
    clean = {k: ("nan" if isinstance(v, float) and not math.isfinite(v) else v) for k, v in fields.items()}
    print(json.dumps(clean, sort_keys=True), flush=True)


class Vehicle:
    def __init__(self, autopilot, loss_timeout_s):
        self.px4 = autopilot == "px4"
        self.mode = PX4_POSCTL if self.px4 else AP_STABILIZE
        self.armed = False
        self.pos = [0.0, 0.0, 0.0]  # NED
        self.vel = [0.0, 0.0, 0.0]
        self.target_vel = [0.0, 0.0, 0.0]
        self.yaw = 0.0
        self.yaw_rate = 0.0
        self.target_yaw_rate = 0.0
        self.takeoff_z = None
        self.last_setpoint = None
        self.loss_timeout_s = loss_timeout_s
        self.landed_state = mav.MAV_LANDED_STATE_ON_GROUND
        self.accel_frd = [0.0, 0.0, 0.0]

    def guided(self):
        return self.mode == (PX4_OFFBOARD if self.px4 else AP_GUIDED)

    def landing(self):
        return self.mode == (PX4_LAND if self.px4 else AP_LAND)

    def set_mode(self, mode, why):
        if mode != self.mode:
            self.mode = mode
            say(event="mode", custom_mode=mode, why=why)

    def set_landed(self, state):
        if state != self.landed_state:
            self.landed_state = state
            say(event="landed_state", state=mav.enums["MAV_LANDED_STATE"][state].name)

    def step(self, now):
        # The autopilot's own command-loss failsafe.
        if self.guided() and self.last_setpoint is not None and self.loss_timeout_s > 0:
            if now - self.last_setpoint > self.loss_timeout_s:
                if self.px4:
                    self.set_mode(PX4_LOITER, "offboard_loss")
                else:
                    say(event="guid_timeout")
                self.target_vel, self.target_yaw_rate = [0.0, 0.0, 0.0], 0.0
                self.last_setpoint = None
        if self.landing() and self.landed_state != mav.MAV_LANDED_STATE_ON_GROUND:
            self.target_vel, self.target_yaw_rate = [0.0, 0.0, LAND_SPEED_M_S], 0.0
            self.set_landed(mav.MAV_LANDED_STATE_LANDING)
        elif self.takeoff_z is not None:
            self.target_vel = [0.0, 0.0, -TAKEOFF_SPEED_M_S]
            if self.pos[2] <= self.takeoff_z:
                self.takeoff_z = None
                self.target_vel = [0.0, 0.0, 0.0]
                self.set_landed(mav.MAV_LANDED_STATE_IN_AIR)
        if not self.armed:
            self.target_vel, self.target_yaw_rate = [0.0, 0.0, 0.0], 0.0
        old = list(self.vel)
        k = STEP_S / TAU_S
        for i in range(3):
            self.vel[i] += (self.target_vel[i] - self.vel[i]) * k
            self.pos[i] += self.vel[i] * STEP_S
        self.yaw_rate += (self.target_yaw_rate - self.yaw_rate) * k
        self.yaw = math.remainder(self.yaw + self.yaw_rate * STEP_S, 2 * math.pi)
        if self.pos[2] >= 0.0:
            self.pos[2] = 0.0
            self.vel[2] = min(self.vel[2], 0.0)
            if self.armed and self.landed_state != mav.MAV_LANDED_STATE_ON_GROUND and self.takeoff_z is None:
                self.set_landed(mav.MAV_LANDED_STATE_ON_GROUND)
                if self.landing():
                    self.armed = False
                    say(event="disarmed", why="landed")
        elif self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND and self.pos[2] < -0.1:
            self.set_landed(mav.MAV_LANDED_STATE_IN_AIR)
        accel_ned = [(self.vel[i] - old[i]) / STEP_S for i in range(3)]
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.accel_frd = [c * accel_ned[0] + s * accel_ned[1], -s * accel_ned[0] + c * accel_ned[1], accel_ned[2] - 9.80665]

    def setpoint(self, m, now):
        body_ned = m.coordinate_frame == mav.MAV_FRAME_BODY_NED
        if m.type_mask != 1479 or not body_ned:
            say(event="setpoint_ignored", why="mask or frame")
            return
        self.last_setpoint = now
        if not (self.guided() and self.armed):
            return
        if self.px4 and self.landed_state == mav.MAV_LANDED_STATE_ON_GROUND and m.vz < 0:
            self.set_landed(mav.MAV_LANDED_STATE_TAKEOFF)
        # BODY_NED: relative to the heading.
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.target_vel = [c * m.vx - s * m.vy, s * m.vx + c * m.vy, m.vz]
        self.target_yaw_rate = m.yaw_rate


class Mock:
    def __init__(self, args):
        self.args = args
        self.conn = mavutil.mavlink_connection(
            args.url, source_system=args.sysid, source_component=1, dialect="ardupilotmega"
        )
        self.v = Vehicle(args.autopilot, args.loss_timeout)
        self.start = time.monotonic()
        # Message id -> period, s (SET_MESSAGE_INTERVAL changes them).
        self.period = {0: 1.0, 1: 0.5, 30: 0.1, 32: 0.1, 105: 0.1, 245: 0.25}
        self.due = {i: 0.0 for i in self.period}
        self.heartbeats = True
        self.velocity_setpoints = 0
        self.imu_sent = 0

    def boot_ms(self):
        return int((time.monotonic() - self.start) * 1000) & 0xFFFFFFFF

    def ack(self, command, result):
        self.conn.mav.command_ack_send(command, result)
        say(event="ack", command=mav.enums["MAV_CMD"][command].name, result=mav.enums["MAV_RESULT"][result].name)

    def command(self, m):
        v, cmd = self.v, m.command
        if cmd == mav.MAV_CMD_DO_SET_MODE:
            mode = int(m.param2) << 16 | int(m.param3) << 24 if v.px4 else int(m.param2)
            if v.px4 and mode == PX4_OFFBOARD and (v.last_setpoint is None or time.monotonic() - v.last_setpoint > 0.5):
                return self.ack(cmd, mav.MAV_RESULT_DENIED)
            v.set_mode(mode, "commanded")
            return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            v.armed = m.param1 == 1.0
            say(event="armed" if v.armed else "disarmed", why="commanded")
            return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_NAV_TAKEOFF:
            if not (v.armed and v.guided()):
                return self.ack(cmd, mav.MAV_RESULT_FAILED)
            v.takeoff_z = -m.param7
            v.set_landed(mav.MAV_LANDED_STATE_TAKEOFF)
            return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_NAV_LAND:
            v.takeoff_z = None
            v.set_mode(PX4_LAND if v.px4 else AP_LAND, "nav_land")
            return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_DO_FLIGHTTERMINATION:
            v.armed = False
            say(event="terminated")
            return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id, interval_us = int(m.param1), m.param2
            if msg_id == 0 and self.args.keep_heartbeat_rate:
                return self.ack(cmd, mav.MAV_RESULT_UNSUPPORTED)
            if msg_id in self.period and interval_us > 0:
                self.period[msg_id] = interval_us / 1e6
                return self.ack(cmd, mav.MAV_RESULT_ACCEPTED)
            return self.ack(cmd, mav.MAV_RESULT_DENIED)
        self.ack(cmd, mav.MAV_RESULT_UNSUPPORTED)

    def receive(self, now):
        while True:
            m = self.conn.recv_match(blocking=False)
            if m is None:
                return
            name = m.get_type()
            if name == "BAD_DATA":
                say(rx="BAD_DATA")
                continue
            fields = m.to_dict()
            fields.pop("mavpackettype", None)
            if name == "COMMAND_LONG":
                fields["command"] = mav.enums["MAV_CMD"][m.command].name
            say(rx=name, t_ns=time.monotonic_ns(), wall_ns=time.time_ns(), src_system=m.get_srcSystem(),
                mavlink2=m.get_msgbuf()[0] == 0xFD, **fields)
            if m.get_srcSystem() == self.args.sysid:
                continue
            if name == "COMMAND_LONG" and m.target_system == self.args.sysid:
                self.command(m)
            elif name == "SET_POSITION_TARGET_LOCAL_NED" and m.target_system == self.args.sysid:
                self.v.setpoint(m, now)
                if m.vx > 0.5:
                    self.velocity_setpoints += 1
                    if self.velocity_setpoints == self.args.takeover_after:
                        # A pilot on the RC link flips the mode switch.
                        self.v.set_mode(PX4_LOITER if self.v.px4 else AP_LOITER, "rc_takeover")
                        self.v.target_vel, self.v.target_yaw_rate = [0.0, 0.0, 0.0], 0.0
            elif name == "PARAM_REQUEST_READ" and m.target_system == self.args.sysid:
                param = "COM_OF_LOSS_T" if self.v.px4 else "GUID_TIMEOUT"
                pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
                if pid == param:
                    self.conn.mav.param_value_send(param.encode(), self.args.loss_timeout, mav.MAV_PARAM_TYPE_REAL32, 1, 0)

    def send_streams(self, now):
        v = self.v
        for msg_id, period in self.period.items():
            if now < self.due[msg_id]:
                continue
            self.due[msg_id] = now + period
            if msg_id == 0:
                if not self.heartbeats:
                    continue
                base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
                ap = mav.MAV_AUTOPILOT_PX4 if v.px4 else mav.MAV_AUTOPILOT_ARDUPILOTMEGA
                state = mav.MAV_STATE_ACTIVE if v.armed else mav.MAV_STATE_STANDBY
                self.conn.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, ap, base, v.mode, state)
            elif msg_id == 1:
                self.conn.mav.sys_status_send(0, 0, 0, 100, 16000, 1000, 87, 0, 0, 0, 0, 0, 0)
            elif msg_id == 30:
                self.conn.mav.attitude_send(self.boot_ms(), 0.0, 0.0, v.yaw, 0.0, 0.0, v.yaw_rate)
            elif msg_id == 32:
                self.conn.mav.local_position_ned_send(self.boot_ms(), *v.pos, *v.vel)
            elif msg_id == 105:
                a = v.accel_frd
                # With --imu-counter the sample's number rides in its x gyro (µrad/s, negligible
                # for the vehicle), so a benchmark can tell each sample on the flow's `imu`.
                gyro_x = 0.0
                if self.args.imu_counter:
                    self.imu_sent += 1
                    gyro_x = self.imu_sent * 1e-6
                self.conn.mav.highres_imu_send(int((now - self.start) * 1e6), a[0], a[1], a[2], gyro_x, 0.0, v.yaw_rate,
                                               0.2, 0.0, 0.4, 1013.0, 0.0, -v.pos[2], 25.0, 0x1FFF)
                if self.args.imu_counter:
                    say(tx="HIGHRES_IMU", n=self.imu_sent, wall_ns=time.time_ns())
            elif msg_id == 245:
                self.conn.mav.extended_sys_state_send(mav.MAV_VTOL_STATE_UNDEFINED, v.landed_state)

    def run(self):
        say(event="started", autopilot=self.args.autopilot, url=self.args.url)
        next_step = time.monotonic()
        silent_at = self.start + self.args.heartbeats_for if self.args.heartbeats_for else None
        while True:
            now = time.monotonic()
            if silent_at is not None and now >= silent_at and self.heartbeats:
                self.heartbeats = False
                say(event="heartbeats_stopped")
            self.receive(now)
            self.v.step(now)
            self.send_streams(now)
            next_step += STEP_S
            # Until the next step, what arrives is read at once: an rx line's stamps are its
            # arrival, not the next step's.
            while (left := next_step - time.monotonic()) > 0:
                # `fd`, not `port`: a tcpin link has no port until it accepts, and its
                # listening socket is what turns readable when the driver connects.
                if select.select([self.conn.fd], [], [], left)[0]:
                    self.receive(time.monotonic())


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", required=True, help="pymavlink address, e.g. udpout:127.0.0.1:14550")
    p.add_argument("--autopilot", choices=["ardupilot", "px4"], default="ardupilot")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--loss-timeout", type=float, default=None,
                   help="GUID_TIMEOUT / COM_OF_LOSS_T, s (default 3.0 / 1.0)")
    p.add_argument("--heartbeats-for", type=float, default=0.0,
                   help="stop sending HEARTBEAT after this many seconds (0: never)")
    p.add_argument("--takeover-after", type=int, default=0,
                   help="after this many velocity setpoints, an RC pilot switches to LOITER (0: never)")
    p.add_argument("--imu-counter", action="store_true",
                   help="number each HIGHRES_IMU in its x gyro (1e-6 rad/s per sample) and print a tx line")
    p.add_argument("--keep-heartbeat-rate", action="store_true",
                   help="refuse SET_MESSAGE_INTERVAL for HEARTBEAT: keep 1 Hz, as some boards do")
    args = p.parse_args()
    if args.loss_timeout is None:
        args.loss_timeout = 1.0 if args.autopilot == "px4" else 3.0
    try:
        Mock(args).run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    sys.exit(main())
