"""Safes: a thick-walled box (30-80 mm) with a heavy inset door (40-80 mm, its free edge bevelled at the back so it
swings clear), a combination dial (a knob link on the door, continuous), a lever or T handle, an inner shelf and
sometimes a keypad and feet.
"""

from __future__ import annotations

import numpy as np

from gamma_jax.objects.procedural.builder import DARK, METAL, SAFE_GREY, STEEL, assemble, box_piece
from gamma_jax.objects.procedural.fronts import door_part, front_leaf, sample_door_dynamics
from gamma_jax.objects.procedural.handles import lever_pieces, rod, t_handle_pieces
from gamma_jax.objects.procedural.microwave import dial_part
from gamma_jax.objects.procedural.parts import PanelStyle
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.3, 0.6), "height": (0.3, 0.8), "depth": (0.3, 0.55), "wall": (0.03, 0.08),
          "door_thickness": (0.04, 0.08)}


def generate_safe(rng: np.random.Generator, name: str) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    wall = float(rng.uniform(*RANGES["wall"]))
    wall = min(wall, 0.18 * width)
    door_t = float(rng.uniform(*RANGES["door_thickness"]))
    gap = float(rng.uniform(0.002, 0.004))
    feet = float(rng.uniform(0.01, 0.03)) if rng.random() < 0.4 else 0.0
    body_rgba = [SAFE_GREY, DARK, (0.20, 0.25, 0.22, 1.0), (0.45, 0.45, 0.42, 1.0)][rng.integers(4)]
    trim = [STEEL, METAL, (0.72, 0.62, 0.35, 1.0)][rng.integers(3)]
    z0, z1 = feet, height
    pieces = [
        box_piece((0, -width / 2, z0), (depth, -width / 2 + wall, z1), "side_a", body_rgba),
        box_piece((0, width / 2 - wall, z0), (depth, width / 2, z1), "side_b", body_rgba),
        box_piece((0, -width / 2 + wall, z0), (depth, width / 2 - wall, z0 + wall), "bottom", body_rgba),
        box_piece((0, -width / 2 + wall, z1 - wall), (depth, width / 2 - wall, z1), "top", body_rgba),
        box_piece((depth - wall, -width / 2 + wall, z0 + wall), (depth, width / 2 - wall, z1 - wall), "back",
                  body_rgba),
    ]
    if feet:
        corners = [(x, y) for y in (-width / 2 + 0.02, width / 2 - 0.06) for x in (0.02, depth - 0.06)]
        for k, (x, y) in enumerate(corners):
            pieces.append(box_piece((x, y, 0), (x + 0.04, y + 0.04, feet), f"foot_{k}", DARK))
    inner_y = (-width / 2 + wall, width / 2 - wall)
    inner_z = (z0 + wall, z1 - wall)
    if inner_z[1] - inner_z[0] > 0.25 and rng.random() < 0.7:
        z = float(rng.uniform(0.4, 0.6)) * (inner_z[1] - inner_z[0]) + inner_z[0]
        pieces.append(box_piece((door_t + 0.02, inner_y[0], z - 0.005), (depth - wall, inner_y[1], z + 0.005), "shelf",
                                body_rgba))

    recess = float(rng.uniform(0.0, 0.006))
    hinge_at_ymin = bool(rng.random() < 0.5)
    leaf = front_leaf((inner_y[0] + gap, inner_y[1] - gap), (inner_z[0] + gap, inner_z[1] - gap), recess, door_t,
                      hinge_at_ymin, gap, axis_ahead=recess)  # axis on the body's front plane
    frame, u_face = leaf.frame, leaf.u0
    dial_v = float(rng.uniform(0.4, 0.55)) * leaf.width
    dial_s = float(rng.uniform(0.55, 0.7)) * leaf.height
    dial_r = float(np.clip(rng.uniform(0.025, 0.045), 0.02, 0.16 * min(leaf.width, leaf.height)))
    extra = [rod(frame, (u_face - 0.002, dial_v, dial_s), "u", 0.004, dial_r * 1.3, 32, "dial_ring", trim)]
    handle_v = float(rng.uniform(0.55, 0.72)) * leaf.width
    handle_s = float(rng.uniform(0.28, 0.4)) * leaf.height
    room_v = 2 * min(handle_v, leaf.width - handle_v) - 0.03
    room_s = 2 * min(handle_s - 0.02, dial_s - 1.3 * dial_r - handle_s - 0.015)
    if rng.random() < 0.5:
        extra += t_handle_pieces(frame, rng, u_face, (handle_v, handle_s), trim, horizontal=room_v >= room_s,
                                 max_length=max(room_v, room_s))
    else:
        hub = rod(frame, (u_face - 0.005, handle_v, handle_s), "u", 0.01, 0.03, 16, "hub", trim)
        extra += [hub] + lever_pieces(frame, rng, u_face - 0.01, (handle_v, handle_s), -1.0, trim, backplate=False,
                                      max_arm=handle_v - 0.02)
    if leaf.height > 0.4 and rng.random() < 0.35:  # keypad above the dial
        pad_s = dial_s + dial_r * 1.3 + 0.03
        for r in range(3):
            for c in range(3):
                v = dial_v + (c - 1) * 0.02
                s = pad_s + r * 0.02
                if s + 0.01 < leaf.height - 0.02:
                    extra.append(frame.box((u_face - 0.003, u_face), (v - 0.007, v + 0.007), (s - 0.007, s + 0.007),
                                           f"key_{r}{c}", DARK))
    style = PanelStyle(face="chamfer" if rng.random() < 0.5 else "flat", chamfer=float(rng.uniform(0.003, 0.01)))
    door = door_part("door_0", leaf, style, None, body_rgba, upper_deg=float(rng.uniform(90, 135)),
                     extra_pieces=extra, **sample_door_dynamics(rng, heavy=True))
    dial_world = frame.world((u_face, dial_v, dial_s))
    dial = dial_part("dial_0", rng, (dial_world[1], dial_world[2]), float(dial_world[0]) - 0.004, dial_r,
                     parent="door_0", rgba=trim)
    return assemble(name, "safe", pieces, [door, dial])
