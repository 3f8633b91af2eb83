"""The world the sim's file describes, built in a pybullet client: floor, the arena's walls and
ceiling, the obstacle boxes and the tag, the same for physics and camera."""

import math
import os
import struct
import tempfile

import numpy as np

WALL_GREY = [0.62, 0.62, 0.62, 1.0]
BOX_GREY = [0.35, 0.35, 0.38, 1.0]
FLOOR_GREY = [0.5, 0.5, 0.5, 1.0]
# The walls stand this thick outside the arena, so nothing inside is drawn twice.
WALL_M = 0.05


def box(client, low, high, rgba, collide=True):
    low, high = np.asarray(low, float), np.asarray(high, float)
    half = (high - low) / 2.0
    visual = client.createVisualShape(client.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=rgba)
    shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=half.tolist()) if collide else -1
    return client.createMultiBody(0, shape, visual, ((low + high) / 2.0).tolist())


def arena(client, world, collide):
    """The floor, four walls and the ceiling around the arena, and the obstacles."""
    (x0, x1), (y0, y1), (z0, z1) = world["arena"]["x_m"], world["arena"]["y_m"], world["arena"]["z_m"]
    w = WALL_M
    box(client, [x0 - 1, y0 - 1, z0 - w], [x1 + 1, y1 + 1, z0], FLOOR_GREY, collide)
    box(client, [x0 - 1, y0 - 1, z1], [x1 + 1, y1 + 1, z1 + w], WALL_GREY, collide)
    box(client, [x1, y0, z0], [x1 + w, y1, z1], WALL_GREY, collide)
    box(client, [x0 - w, y0, z0], [x0, y1, z1], WALL_GREY, collide)
    box(client, [x0, y1, z0], [x1, y1 + w, z1], WALL_GREY, collide)
    box(client, [x0, y0 - w, z0], [x1, y0, z1], WALL_GREY, collide)
    for obstacle in world.get("obstacles", []):
        box(client, obstacle["min_m"], obstacle["max_m"], BOX_GREY, collide)
    wall = world.get("tag_wall")
    if wall is not None:
        tag_wall(client, wall, (x0, x1, y0, y1, z0, z1), collide)


def seen_arena(client, world):
    """The arena as the camera sees it: the inside faces of the floor, walls and ceiling and the
    front of the tag's wall as single quads, and the obstacle boxes. Drawing thin boxes instead
    costs pybullet's tiny renderer about twice the time a frame: it tests every pixel of each
    triangle's screen rectangle, and a box has twelve triangles where a face seen needs two."""
    (x0, x1), (y0, y1), (z0, z1) = world["arena"]["x_m"], world["arena"]["y_m"], world["arena"]["z_m"]
    # (corners, normal into the room) per face.
    floor = [(([x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]), (0, 0, 1))]
    walls = [
        (([x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]), (0, 0, -1)),
        (([x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]), (-1, 0, 0)),
        (([x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]), (1, 0, 0)),
        (([x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]), (0, -1, 0)),
        (([x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]), (0, 1, 0)),
    ]
    wall = world.get("tag_wall")
    if wall is not None and not on_a_face(wall, walls):
        normal = np.asarray(wall["normal"], float)
        along = np.array([-normal[1], normal[0], 0.0]) * math.hypot(x1 - x0, y1 - y0)
        point = np.asarray(wall["point_m"], float)
        low, high = np.array([0, 0, z0 - point[2]]), np.array([0, 0, z1 - point[2]])
        corners = [point + a + z for a, z in ((-along, low), (along, low), (along, high), (-along, high))]
        walls.append((corners, normal))
    with tempfile.TemporaryDirectory(prefix="hitl-arena-") as scratch:
        quads(client, floor, FLOOR_GREY, os.path.join(scratch, "floor.obj"))
        quads(client, walls, WALL_GREY, os.path.join(scratch, "walls.obj"))
    for obstacle in world.get("obstacles", []):
        box(client, obstacle["min_m"], obstacle["max_m"], BOX_GREY, collide=False)


def on_a_face(wall, faces) -> bool:
    """Whether the tag's wall is one of the arena's (the usual case: drawn once, not twice)."""
    normal, point = np.asarray(wall["normal"], float), np.asarray(wall["point_m"], float)
    return any(
        np.dot(normal, face_normal) > 0.9999 and abs(np.dot(point - np.asarray(face[0], float), normal)) < 1e-6
        for face, face_normal in faces
    )


def quads(client, faces, rgba, path):
    """Flat four-cornered faces, `(corners, normal)` each, as one mesh file (pybullet's EGL
    renderer draws only meshes it loads from files), each wound counter-clockwise as seen from
    where its normal points. The corners take a texture's corners in their order (bottom-left,
    bottom-right, top-right, top-left; OpenGL's texture rows go up, so v = 0 is its bottom row)."""
    with open(path, "w") as out:
        out.write("vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n")
        for k, (face, normal) in enumerate(faces):
            corners = [np.asarray(c, float) for c in face]
            uvs = [1, 2, 3, 4]
            if np.dot(np.cross(corners[1] - corners[0], corners[2] - corners[0]), normal) < 0:
                corners.reverse()
                uvs.reverse()
            for corner in corners:
                out.write("v {:.6f} {:.6f} {:.6f}\n".format(*corner))
            out.write("vn {:.6f} {:.6f} {:.6f}\n".format(*normal))
            v = [f"{4 * k + i + 1}/{uvs[i]}/{k + 1}" for i in range(4)]
            out.write(f"f {v[0]} {v[1]} {v[2]}\nf {v[0]} {v[2]} {v[3]}\n")
    visual = client.createVisualShape(client.GEOM_MESH, fileName=path, meshScale=[1, 1, 1], rgbaColor=rgba)
    return client.createMultiBody(0, -1, visual, [0, 0, 0])


def tag_wall(client, wall, bounds, collide):
    """The wall the tag hangs on, as the sim has it: the whole plane through the tag, floor to
    ceiling, behind it (it coincides with an arena wall when the tag is on one)."""
    x0, x1, y0, y1, z0, z1 = bounds
    normal = np.asarray(wall["normal"], float)
    span = math.hypot(x1 - x0, y1 - y0)
    half = [WALL_M / 2.0, span, (z1 - z0) / 2.0]
    centre = np.asarray(wall["point_m"], float) - normal * WALL_M / 2.0
    centre[2] = (z0 + z1) / 2.0
    orientation = client.getQuaternionFromEuler([0.0, 0.0, math.atan2(normal[1], normal[0])])
    visual = client.createVisualShape(client.GEOM_BOX, halfExtents=half, rgbaColor=WALL_GREY)
    shape = client.createCollisionShape(client.GEOM_BOX, halfExtents=half) if collide else -1
    client.createMultiBody(0, shape, visual, centre.tolist(), orientation)


def tag(client, tag_spec):
    """The tag as a textured quad a few millimetres in front of its wall: `corners` are the outer
    corners of its white border (bottom-left, bottom-right, top-right, top-left as seen from the
    front) and `cells` its rows from the top, 1 for white."""
    cells = np.asarray(tag_spec["cells"], dtype=np.uint8)
    scale = 16  # texels per cell: sharp edges under pybullet's bilinear lookup
    texels = np.kron(cells * 255, np.ones((scale, scale), dtype=np.uint8))
    corners = np.asarray(tag_spec["corners"], float)
    normal = np.asarray(tag_spec["normal"], float)
    # 5 mm: nearer, OpenGL's depth test mixes the tag with its wall at a few metres (EGL).
    corners = corners + normal * 0.005
    with tempfile.TemporaryDirectory(prefix="hitl-tag-") as scratch:
        # Uncompressed 24-bit TGA, rows from the top: a format pybullet's texture loader reads.
        height, width = texels.shape
        header = bytes([0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0]) + struct.pack("<HHBB", width, height, 24, 0x20)
        texture_path = os.path.join(scratch, "tag.tga")
        with open(texture_path, "wb") as out:
            out.write(header + np.repeat(texels[:, :, None], 3, axis=2).tobytes())
        texture = client.loadTexture(texture_path)
        body = quads(client, [(corners, normal)], [1, 1, 1, 1], os.path.join(scratch, "tag.obj"))
    client.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1])
    return body
