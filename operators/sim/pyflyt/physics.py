"""The physics role: one PyFlyt QuadX in flight mode 5 (body u, v, yaw rate, vertical velocity:
FLU, z up, as the sim's commands), inside the world's boxes. It steps when asked, in PyFlyt's
own control periods, and reports the pose and body-frame velocities after the last step."""

from importlib import metadata

import numpy as np
from PyFlyt.core import Aviary

import scene

# PyFlyt's mode 5: [u, v, vr, vz].
MODE_BODY_VELOCITY = 5
# A request steps at most this many control periods (1 s): a stalled caller is a pause.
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
        self.aviary = Aviary(
            start_pos=np.array([position], float),
            start_orn=np.array([[0.0, 0.0, yaw]], float),
            drone_type="quadx",
            render=False,
            seed=int(request.get("seed", 0)) or None,
        )
        scene.arena(self.aviary, world, collide=True)
        self.aviary.register_all_new_bodies()
        self.drone = self.aviary.drones[0]
        # Read when a mode makes its controllers.
        self.drone.Ki_lin_vel = VELOCITY_KI
        self.aviary.set_mode(MODE_BODY_VELOCITY)
        self.armed = True
        self.last_velocity = np.zeros(3)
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

    def step(self, request: dict) -> dict:
        """`n` control periods towards `setpoint` [u, v, yaw rate, vz]; `armed: false` stops the
        motors (landed, or killed: it falls)."""
        n = max(0, min(int(request["n"]), MAX_STEPS))
        armed = bool(request.get("armed", True))
        if armed != self.armed:
            self.aviary.set_armed(armed)
            self.armed = armed
            if armed:
                self.drone.set_mode(MODE_BODY_VELOCITY)
                self.height_ref = float(self.drone.state[3][2])
        setpoint = np.asarray(request["setpoint"], float)
        if setpoint.shape != (4,) or not np.all(np.isfinite(setpoint)):
            raise ValueError(f"setpoint must be 4 finite numbers, got {request['setpoint']!r}")
        period = float(self.aviary.step_period)
        for _ in range(n):
            if armed:
                self.drone.setpoint = self.track(setpoint, period)
                self.aviary.step()
            else:
                # Disarmed, PyFlyt skips the drone; gravity and contacts still apply.
                self.aviary.stepSimulation()
                self.drone.update_state()
        return self.state(n * float(self.aviary.step_period))

    def track(self, setpoint: np.ndarray, period: float) -> np.ndarray:
        """PyFlyt's vertical loop lets the vehicle sink (about 0.1 m/s at vz = 0 while it moves),
        so the vertical speed asked for also follows the height the commands have asked for,
        as an autopilot's altitude hold does."""
        height = self.drone.state[3][2]
        self.height_ref += setpoint[3] * period
        # Never further than a metre off: a vehicle held back (a wall, the floor) does not leap
        # when it is free.
        self.height_ref = float(np.clip(self.height_ref, height - 1.0, height + 1.0))
        return np.array([*setpoint[:3], setpoint[3] + HEIGHT_GAIN * (self.height_ref - height)])

    def state(self, dt: float) -> dict:
        ang_vel, ang_pos, lin_vel, lin_pos = self.drone.state
        velocity = np.asarray(lin_vel, float)
        accel = (velocity - self.last_velocity) / dt if dt > 0 else np.zeros(3)
        self.last_velocity = velocity
        return {
            "position_m": [float(v) for v in lin_pos],
            "yaw_rad": float(ang_pos[2]),
            "roll_pitch_rad": [float(ang_pos[0]), float(ang_pos[1])],
            "velocity_body_m_s": [float(v) for v in velocity],
            "accel_body_m_s2": [float(v) for v in accel],
            "gyro_rad_s": [float(v) for v in ang_vel],
            "time_s": float(self.aviary.elapsed_time),
        }

