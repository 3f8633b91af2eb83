"""The physics role: one PyFlyt QuadX in flight mode 5 (body u, v, yaw rate, vertical velocity:
FLU, z up, as the sim's commands), inside the world's boxes. It steps when asked, in PyFlyt's
own control periods, and reports the pose and velocities after the last step."""

import math
from importlib import metadata

import numpy as np
from PyFlyt.core import Aviary

import scene

# PyFlyt's mode 5: [u, v, vr, vz].
MODE_BODY_VELOCITY = 5
# A request steps at most this many control periods (1 s): a stalled caller is a pause. The sim
# never asks for more (operators/sim/src/pyflyt/physics.rs, MAX_STEPS).
MAX_STEPS = 120
# The bridge's height hold on top of PyFlyt's vertical loop (see `Physics.track`), 1/s.
HEIGHT_GAIN = 1.5
# PyFlyt's cf2x velocity loop has an integral term (0.3) that winds up while the vehicle
# accelerates: 16 % over a 1 m/s command, for seconds. Its drag is so small that holding a speed
# needs almost no tilt, so the proportional and derivative terms alone track within 1 %.
VELOCITY_KI = np.array([0.0, 0.0])


class Physics:
    def __init__(self, request: dict, log):
        world = request["world"]
        position, yaw = request["start"]["position_m"], request["start"]["yaw_rad"]
        self.max_vz = float(request.get("max_vz_m_s", 1.0))
        self.aviary = Aviary(
            start_pos=np.array([position], float),
            start_orn=np.array([[0.0, 0.0, yaw]], float),
            drone_type="quadx",
            render=False,
            seed=int(request["seed"]),
        )
        # The world's own floor (at arena.z_m[0]) is the floor, not PyFlyt's plane at z = 0.
        self.aviary.removeBody(self.aviary.planeId)
        scene.arena(self.aviary, world, collide=True)
        self.aviary.register_all_new_bodies()
        self.drone = self.aviary.drones[0]
        # Read when a mode makes its controllers.
        self.drone.Ki_lin_vel = VELOCITY_KI
        self.aviary.set_mode(MODE_BODY_VELOCITY)
        self.armed = True
        self.last_velocity = np.zeros(3)
        self.time_s = 0.0
        self.log = log
        # PyFlyt's first step compiles its controllers (numba, seconds): done here, before the
        # flow flies, so that no step of an episode stalls the sim's loop.
        self.aviary.step()
        self.reset({"position_m": position, "yaw_rad": yaw})

    def describe(self) -> dict:
        return {"pyflyt": metadata.version("PyFlyt"), "step_s": float(self.aviary.step_period)}

    def handle(self, request: dict):
        op = request["op"]
        if op == "step":
            return self.step(request)
        if op == "reset":
            return self.reset(request)
        if op == "halt":
            return self.halt()
        raise ValueError(f"unknown op {op!r}")

    def reset(self, request: dict) -> dict:
        """The vehicle hovering at a new start, its controllers fresh."""
        drone = self.drone
        drone.start_pos = np.asarray(request["position_m"], float)
        drone.start_orn = np.asarray(self.aviary.getQuaternionFromEuler([0.0, 0.0, request["yaw_rad"]]))
        drone.reset()
        self.aviary.resetBaseVelocity(drone.Id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        drone.set_mode(MODE_BODY_VELOCITY)
        drone.update_state()
        self.aviary.set_armed(True)
        self.armed = True
        self.last_velocity = np.zeros(3)
        self.height_ref = float(drone.start_pos[2])
        return self.state(0.0)

    def halt(self) -> dict:
        """The e-stop: the vehicle stops moving horizontally and turning now (its vertical speed
        stays, for the landing that follows), its controllers fresh — as the builtin engine."""
        drone = self.drone
        linear, _ = self.aviary.getBaseVelocity(drone.Id)
        position, orientation = self.aviary.getBasePositionAndOrientation(drone.Id)
        # Level too: a vehicle left pitched would speed up again until its attitude loop acted.
        yaw = self.aviary.getEulerFromQuaternion(orientation)[2]
        level = self.aviary.getQuaternionFromEuler([0.0, 0.0, yaw])
        self.aviary.resetBasePositionAndOrientation(drone.Id, position, level)
        self.aviary.resetBaseVelocity(drone.Id, [0.0, 0.0, linear[2]], [0.0, 0.0, 0.0])
        drone.set_mode(MODE_BODY_VELOCITY)
        drone.update_state()
        self.height_ref = float(drone.state[3][2])
        return self.state(0.0)

    def step(self, request: dict) -> dict:
        """`n` control periods towards `setpoint` [u, v, yaw rate, vz]; `armed: false` stops the
        motors (landed, or killed: it falls)."""
        n = max(0, min(int(request["n"]), MAX_STEPS))
        armed = bool(request.get("armed", True))
        setpoint = np.asarray(request["setpoint"], float)
        if setpoint.shape != (4,) or not np.all(np.isfinite(setpoint)):
            raise ValueError(f"setpoint must be 4 finite numbers, got {request['setpoint']!r}")
        if armed != self.armed:
            self.aviary.set_armed(armed)
            self.armed = armed
            if armed:
                self.drone.set_mode(MODE_BODY_VELOCITY)
                self.height_ref = float(self.drone.state[3][2])
        period = float(self.aviary.step_period)
        for _ in range(n):
            self.time_s += period
            if armed:
                self.drone.setpoint = self.track(setpoint, period)
                self.aviary.step()
            else:
                # Disarmed, PyFlyt's step skips the drone: pybullet's own steps, as many as one
                # control period holds, so that gravity and contacts keep time.
                for _ in range(self.aviary.updates_per_step):
                    self.aviary.stepSimulation()
                self.drone.update_state()
        return self.state(n * period)

    def track(self, setpoint: np.ndarray, period: float) -> np.ndarray:
        """PyFlyt's vertical loop lets the vehicle sink (about 0.1 m/s at vz = 0 while it moves),
        so the vertical speed asked for also follows the height the commands have asked for,
        as an autopilot's altitude hold does — never faster than the vehicle's vz limit."""
        height = self.drone.state[3][2]
        self.height_ref += setpoint[3] * period
        # Never further than a metre off: a vehicle held back (a wall, the floor) does not leap
        # when it is free.
        self.height_ref = float(np.clip(self.height_ref, height - 1.0, height + 1.0))
        vz = setpoint[3] + HEIGHT_GAIN * (self.height_ref - height)
        return np.array([*setpoint[:3], float(np.clip(vz, -self.max_vz, self.max_vz))])

    def state(self, dt: float) -> dict:
        """The pose; velocities in the sim's body frame, which turns with the yaw only (x forward,
        y left, z up), as the builtin engine's; touching anything, for the landing."""
        _, ang_pos, _, lin_pos = self.drone.state
        linear, angular = self.aviary.getBaseVelocity(self.drone.Id)
        yaw = float(ang_pos[2])
        c, s = math.cos(yaw), math.sin(yaw)
        velocity = np.array([c * linear[0] + s * linear[1], -s * linear[0] + c * linear[1], linear[2]])
        accel = (velocity - self.last_velocity) / dt if dt > 0 else np.zeros(3)
        self.last_velocity = velocity
        return {
            "position_m": [float(v) for v in lin_pos],
            "yaw_rad": yaw,
            "velocity_m_s": [float(v) for v in velocity],
            "accel_m_s2": [float(v) for v in accel],
            "yaw_rate_rad_s": float(angular[2]),
            "contact": len(self.aviary.getContactPoints(bodyA=self.drone.Id)) > 0,
            "time_s": self.time_s,
        }
