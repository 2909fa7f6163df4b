"""Box-only cabinets for the gripper tests: a drawer and a door with bar handles (procedural builder pieces, so the
scenes stay tiny: 10 object boxes, 3 hand boxes), and the handle grasp a proposal would make on them."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from gamma_jax.objects.procedural.builder import assemble, box_piece, prismatic_part, revolute_part

W, H, D = 0.4, 0.25, 0.35


def carcass(height):
    return [box_piece((0, -W / 2, 0), (D, -W / 2 + 0.015, height), "side_l"),
            box_piece((0, W / 2 - 0.015, 0), (D, W / 2, height), "side_r"),
            box_piece((0, -W / 2, 0), (D, W / 2, 0.015), "bottom"),
            box_piece((0, -W / 2, height - 0.015), (D, W / 2, height), "top"),
            box_piece((D - 0.01, -W / 2, 0), (D, W / 2, height), "back")]


def drawer_object():
    """A drawer with a 14 cm horizontal bar handle (12 mm square) on two posts, sliding out along -X."""
    z = H / 2
    pieces = [box_piece((-0.018, -W / 2 + 0.017, 0.017), (0.0, W / 2 - 0.017, H - 0.017), "front"),
              box_piece((0.0, -W / 2 + 0.03, 0.03), (D - 0.03, W / 2 - 0.03, 0.04), "tray"),
              box_piece((-0.05, -0.07, z - 0.006), (-0.038, 0.07, z + 0.006), "bar"),
              box_piece((-0.038, -0.065, z - 0.005), (-0.018, -0.055, z + 0.005), "post_l"),
              box_piece((-0.038, 0.055, z - 0.005), (-0.018, 0.065, z + 0.005), "post_r")]
    part = prismatic_part("drawer", "drawer", pieces, origin=(-0.018, 0, z), direction=(-1, 0, 0), upper=0.3,
                          damping=5.0, friction=0.2)
    return assemble("test_drawer", "cabinet", carcass(H), [part])


def door_object():
    """A 40 x 50 cm door hinged on its left edge with a vertical 14 cm bar handle near the right edge."""
    h = 0.5
    pieces = [box_piece((-0.018, -W / 2, 0.0), (0.0, W / 2, h), "panel"),
              box_piece((-0.05, W / 2 - 0.05, h / 2 - 0.07), (-0.038, W / 2 - 0.038, h / 2 + 0.07), "bar"),
              box_piece((-0.038, W / 2 - 0.049, h / 2 - 0.065), (-0.018, W / 2 - 0.039, h / 2 - 0.055), "post_b"),
              box_piece((-0.038, W / 2 - 0.049, h / 2 + 0.055), (-0.018, W / 2 - 0.039, h / 2 + 0.065), "post_t")]
    part = revolute_part("door", "door", pieces, hinge_point=(-0.018, -W / 2, h / 2), hinge_direction=(0, 0, 1),
                         outward=(-1, 0, 0), upper=math.pi / 2, damping=0.5, friction=0.05)
    return assemble("test_door", "cabinet", carcass(h), [part])


def handle_grasp(gscene, part: int = 0):
    """(centre, rotation [closing, y, approach], width, joint axis, joint anchor) of the part's outermost geom."""
    model, data = gscene.model, mujoco.MjData(gscene.model)
    mujoco.mj_forward(model, data)
    joint = gscene.scene.part_joints[part]
    axis, anchor = data.xaxis[joint].copy(), data.xanchor[joint].copy()
    geoms = np.nonzero(gscene.scene.geom_part == part + 1)[0]
    outward = np.array([-1.0, 0.0, 0.0])  # the front faces -X
    bar = geoms[np.argmax(data.geom_xpos[geoms] @ outward)]
    centre, frame, half = data.geom_xpos[bar].copy(), data.geom_xmat[bar].reshape(3, 3), model.geom_size[bar]
    approach = -outward
    across = [k for k in range(3) if abs(frame[:, k] @ approach) < 0.5]
    k = min(across, key=lambda i: half[i])
    closing = frame[:, k] * np.sign(frame[:, k].sum() or 1.0)
    rotation = np.stack([closing, np.cross(approach, closing), approach], axis=1)
    return centre, rotation, 2 * half[k], axis, anchor
