"""The camera role: the world drawn by pybullet from the pose the sim hands over, through the
sim's pinhole (intrinsics, resolution, tilt), as mono8. Its own pybullet client, in its own
process: drawing never holds up the physics."""

import math

import numpy as np
import pybullet
from pybullet_utils import bullet_client

import scene
from hitl_worker import stderr_away


class Camera:
    def __init__(self, request: dict, log):
        self.client = bullet_client.BulletClient(pybullet.DIRECT)
        self.renderer = self.client.ER_TINY_RENDERER
        self.renderer_name = "tiny"
        # The plugin first: EGL draws only the bodies made after it is loaded (an EGL camera on
        # a scene made before it sees an empty world).
        if request.get("renderer") == "egl":
            self.renderer_name = self.load_egl(log)
        scene.seen_arena(self.client, request["world"])
        scene.tag(self.client, request["tag"])
        cam = request["camera"]
        self.width, self.height = int(cam["width"]), int(cam["height"])
        self.pitch_down = math.radians(float(cam.get("pitch_down_deg", 0.0)))
        self.projection = projection(cam, near=0.05, far=50.0)
        # The first frame sets the renderer up: before the flow flies, not on its first frame.
        self.render([0.0, 0.0, 1.0], 0.0)

    def load_egl(self, log) -> str:
        """EGL (OpenGL without a display) when the machine has it, else one line and the tiny
        renderer."""
        try:
            import pkgutil

            egl = pkgutil.get_loader("eglRenderer")
            if egl is None:
                raise RuntimeError("pybullet has no eglRenderer plugin")
            with stderr_away():
                loaded = self.client.loadPlugin(egl.get_filename(), "_eglRendererPlugin")
            if loaded < 0:
                raise RuntimeError("pybullet's eglRenderer plugin did not load")
        except Exception as failure:
            log("WARN", f"EGL unavailable ({failure}); rendering with pybullet's tiny renderer")
            return "tiny"
        self.renderer = self.client.ER_BULLET_HARDWARE_OPENGL
        return "egl"

    def describe(self) -> dict:
        return {"renderer": self.renderer_name, "width": self.width, "height": self.height}

    def handle(self, request: dict):
        if request["op"] != "render":
            raise ValueError(f"unknown op {request['op']!r}")
        pixels = self.render(request["position_m"], float(request["yaw_rad"]))
        return {"ok": True, "width": self.width, "height": self.height, "bytes": len(pixels)}, pixels

    def render(self, position, yaw: float) -> bytes:
        eye = np.asarray(position, float)
        forward = np.array(
            [math.cos(yaw) * math.cos(self.pitch_down), math.sin(yaw) * math.cos(self.pitch_down), -math.sin(self.pitch_down)]
        )
        view = self.client.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), [0.0, 0.0, 1.0])
        _, _, rgba, _, _ = self.client.getCameraImage(
            self.width,
            self.height,
            view,
            self.projection,
            renderer=self.renderer,
            shadow=0,
            lightDirection=[-1.0, 0.5, 2.0],
            flags=self.client.ER_NO_SEGMENTATION_MASK,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3].astype(np.uint16)
        # ITU-R BT.601 luma, as OpenCV's and the sim's grey.
        grey = (rgb[:, :, 0] * 77 + rgb[:, :, 1] * 150 + rgb[:, :, 2] * 29) >> 8
        return grey.astype(np.uint8).tobytes()


def projection(cam: dict, near: float, far: float) -> list:
    """OpenGL's projection for a pinhole with these intrinsics (column-major, as pybullet takes
    it): the principal point may sit off centre."""
    w, h = float(cam["width"]), float(cam["height"])
    fx, fy = float(cam["fx"]), float(cam["fy"])
    cx = float(cam["cx"]) if cam.get("cx") is not None else w / 2.0
    cy = float(cam["cy"]) if cam.get("cy") is not None else h / 2.0
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * fx / w
    m[1, 1] = 2.0 * fy / h
    m[0, 2] = 1.0 - 2.0 * cx / w
    m[1, 2] = 2.0 * cy / h - 1.0
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2.0 * far * near / (far - near)
    m[3, 2] = -1.0
    return m.T.reshape(-1).tolist()
