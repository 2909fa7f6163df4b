"""Room doors: a leaf hinged in a frame (jambs, head, stops, optional casing, threshold and wall stub) with a lever
handle on both faces at the free side. The leaf opens toward -X, so the camera side is the pull side.
"""

from __future__ import annotations

import numpy as np

from gamma_jax.objects.procedural.builder import METAL, PAINT, STEEL, WOOD, WOOD_DARK, DARK, Frame, X, assemble, \
    box_piece
from gamma_jax.objects.procedural.fronts import door_part, front_leaf
from gamma_jax.objects.procedural.handles import lever_pieces
from gamma_jax.objects.procedural.parts import PanelStyle
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"leaf_width": (0.7, 1.0), "leaf_height": (1.9, 2.2), "leaf_thickness": (0.035, 0.05)}


def generate_door(rng: np.random.Generator, name: str) -> ArticulatedObject:
    leaf_w = float(rng.uniform(*RANGES["leaf_width"]))
    leaf_h = float(rng.uniform(*RANGES["leaf_height"]))
    leaf_t = float(rng.uniform(*RANGES["leaf_thickness"]))
    gap = float(rng.uniform(0.002, 0.005))
    jamb_t = float(rng.uniform(0.02, 0.04))
    jamb_d = float(rng.uniform(max(0.09, leaf_t + 0.04), 0.2))
    threshold = float(rng.uniform(0.008, 0.02)) if rng.random() < 0.3 else 0.0
    under_gap = float(rng.uniform(0.006, 0.015))
    frame_rgba, leaf_rgba = [(PAINT, PAINT), (WOOD, WOOD), (PAINT, WOOD_DARK), (WOOD_DARK, WOOD_DARK)][rng.integers(4)]
    wall_rgba = (0.85, 0.84, 0.80, 1.0)

    leaf_z = (threshold + under_gap, threshold + under_gap + leaf_h)
    opening_y = (-leaf_w / 2 - gap, leaf_w / 2 + gap)
    head_z = leaf_z[1] + gap
    pieces = [
        box_piece((0, opening_y[0] - jamb_t, 0), (jamb_d, opening_y[0], head_z + jamb_t), "jamb_left", frame_rgba),
        box_piece((0, opening_y[1], 0), (jamb_d, opening_y[1] + jamb_t, head_z + jamb_t), "jamb_right", frame_rgba),
        box_piece((0, opening_y[0], head_z), (jamb_d, opening_y[1], head_z + jamb_t), "head", frame_rgba),
    ]
    stop_t, stop_w = float(rng.uniform(0.008, 0.015)), float(rng.uniform(0.01, 0.016))
    stop_x = (leaf_t + 0.002, leaf_t + 0.002 + stop_w)
    pieces += [
        box_piece((stop_x[0], opening_y[0], threshold), (stop_x[1], opening_y[0] + stop_t, head_z), "stop_left",
                  frame_rgba),
        box_piece((stop_x[0], opening_y[1] - stop_t, threshold), (stop_x[1], opening_y[1], head_z), "stop_right",
                  frame_rgba),
        box_piece((stop_x[0], opening_y[0] + stop_t, head_z - stop_t), (stop_x[1], opening_y[1] - stop_t, head_z),
                  "stop_head", frame_rgba),
    ]
    if threshold:
        pieces.append(box_piece((0, opening_y[0], 0), (jamb_d, opening_y[1], threshold), "threshold",
                                WOOD_DARK if rng.random() < 0.5 else METAL))

    outer_y = (opening_y[0] - jamb_t, opening_y[1] + jamb_t)
    top_z = head_z + jamb_t
    casing_t = 0.0
    if rng.random() < 0.7:
        casing_t, casing_w = float(rng.uniform(0.01, 0.02)), float(rng.uniform(0.05, 0.09))
        reveal = float(rng.uniform(0.003, 0.006))
        inner = (opening_y[0] - reveal, opening_y[1] + reveal)
        casing_top = head_z + reveal
        for face, x in (("front", (-casing_t, 0.0)), ("back", (jamb_d, jamb_d + casing_t))):
            pieces += [
                box_piece((x[0], inner[0] - casing_w, 0), (x[1], inner[0], casing_top + casing_w),
                          f"casing_{face}_left", frame_rgba),
                box_piece((x[0], inner[1], 0), (x[1], inner[1] + casing_w, casing_top + casing_w),
                          f"casing_{face}_right", frame_rgba),
                box_piece((x[0], inner[0], casing_top), (x[1], inner[1], casing_top + casing_w), f"casing_{face}_head",
                          frame_rgba),
            ]
    if rng.random() < 0.5:
        stub = float(rng.uniform(0.1, 0.4))
        wall_top = top_z + float(rng.uniform(0.05, 0.35))
        pieces += [
            box_piece((0, outer_y[0] - stub, 0), (jamb_d, outer_y[0], wall_top), "wall_left", wall_rgba),
            box_piece((0, outer_y[1], 0), (jamb_d, outer_y[1] + stub, wall_top), "wall_right", wall_rgba),
            box_piece((0, outer_y[0], top_z), (jamb_d, outer_y[1], wall_top), "wall_header", wall_rgba),
        ]

    face = str(rng.choice(["flat", "chamfer", "shaker"], p=[0.4, 0.25, 0.35]))
    style = PanelStyle(face=face, chamfer=float(rng.uniform(0.002, 0.005)) if face == "chamfer" else 0.0,
                       stile=float(rng.uniform(0.1, 0.15)), recess=float(rng.uniform(0.006, 0.012)))
    hinge_at_ymin = bool(rng.random() < 0.5)
    leaf = front_leaf((-leaf_w / 2, leaf_w / 2), leaf_z, 0.0, leaf_t, hinge_at_ymin, gap,
                      axis_ahead=casing_t + 0.002)
    backset = float(rng.uniform(0.055, 0.07))
    lever_v = leaf.width - backset
    lever_s = float(rng.uniform(0.95, 1.08)) - leaf_z[0]
    lever_seed = int(rng.integers(2**31))
    handle_rgba = [METAL, STEEL, DARK][rng.integers(3)]
    backplate = bool(rng.random() < 0.6)
    levers = lever_pieces(leaf.frame, np.random.default_rng(lever_seed), leaf.u0, (lever_v, lever_s), -1.0,
                          handle_rgba, backplate)
    back_frame = Frame(leaf.frame.origin, tuple(-X), leaf.frame.v, leaf.frame.s)
    levers += [p for p in lever_pieces(back_frame, np.random.default_rng(lever_seed), -(leaf.u0 + leaf_t),
                                       (lever_v, lever_s), -1.0, handle_rgba, backplate)]
    part = door_part("door_0", leaf, style, None, leaf_rgba, upper_deg=float(rng.uniform(90, 110)),
                     extra_pieces=levers, damping=float(rng.uniform(1.0, 3.0)), friction=float(rng.uniform(0.05, 0.3)))
    return assemble(name, "door", pieces, [part])
