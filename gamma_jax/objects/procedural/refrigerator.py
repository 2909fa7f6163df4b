"""Refrigerators: an insulated shell and doors in front of it: one door, top freezer + main door, bottom freezer
drawer, side-by-side doors, or French doors over a freezer drawer. Long vertical bar handles near the free edges;
glass shelves, crisper bins and door bins inside.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gamma_jax.objects.procedural.builder import APPLIANCE, DARK, GLASS, METAL, STEEL, assemble, box_piece
from gamma_jax.objects.procedural.fronts import door_part, drawer_part, front_leaf, sample_door_dynamics
from gamma_jax.objects.procedural.handles import sample_handle
from gamma_jax.objects.procedural.parts import PanelStyle
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.55, 0.9), "height": (1.4, 1.9), "depth": (0.6, 0.75)}
LAYOUTS = ("single", "top_freezer", "bottom_freezer", "side_by_side", "french")


def _door_bins(rng, leaf, compartment_z, free_wall_v: float, hinge_wall_v: float, rgba):
    """Open bins on the inner face of a door that reach into the compartment but stay within the swing radius."""
    depth = float(rng.uniform(0.06, 0.11))
    u = (leaf.u0 + leaf.thickness - 0.001, leaf.u0 + leaf.thickness + 0.006 + depth)
    v_lo = hinge_wall_v + 0.015
    v_hi = math.sqrt(max((free_wall_v - 0.015) ** 2 - u[1] ** 2, 0.0))
    z_lo = compartment_z[0] - leaf.frame.origin[2] + 0.05
    z_hi = compartment_z[1] - leaf.frame.origin[2] - 0.08
    count = int(rng.integers(2, 5))
    if v_hi - v_lo < 0.15 or z_hi - z_lo < 0.3:
        return []
    pieces = []
    for k in range(count):
        s0 = z_lo + (k + 0.2) * (z_hi - z_lo) / count
        lip = float(rng.uniform(0.04, 0.09))
        pieces.append(leaf.frame.box((u[0], u[1]), (v_lo, v_hi), (s0, s0 + 0.006), f"bin_{k}_floor", rgba))
        pieces.append(leaf.frame.box((u[1] - 0.005, u[1]), (v_lo, v_hi), (s0, s0 + lip), f"bin_{k}_lip", rgba))
    return pieces


def generate_refrigerator(rng: np.random.Generator, name: str) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    wall = float(rng.uniform(0.03, 0.06))
    gap = float(rng.uniform(0.003, 0.005))
    door_t = float(rng.uniform(0.04, 0.07))
    kick = float(rng.uniform(0.03, 0.1))
    cover = float(rng.uniform(0.008, 0.018))
    layout_weights = np.array([0.2, 0.3, 0.2, 0.15 if width > 0.7 else 0.0, 0.15 if width > 0.7 else 0.0])
    layout = str(rng.choice(LAYOUTS, p=layout_weights / layout_weights.sum()))
    body_rgba = [APPLIANCE, STEEL, DARK, (0.80, 0.82, 0.84, 1.0)][rng.integers(4)]
    liner = (0.95, 0.96, 0.97, 1.0)
    handle_rgba = [METAL, STEEL, DARK][rng.integers(3)]
    top = height - cover
    x_front = -(gap + door_t)
    pieces = [
        box_piece((0, -width / 2, kick), (depth, -width / 2 + wall, top), "side_a", body_rgba),
        box_piece((0, width / 2 - wall, kick), (depth, width / 2, top), "side_b", body_rgba),
        box_piece((0, -width / 2 + wall, top - wall), (depth, width / 2 - wall, top), "top", body_rgba),
        box_piece((0, -width / 2 + wall, kick), (depth, width / 2 - wall, kick + wall), "bottom", body_rgba),
        box_piece((depth - wall, -width / 2 + wall, kick + wall), (depth, width / 2 - wall, top - wall), "back",
                  body_rgba),
        box_piece((float(rng.uniform(0.01, 0.05)), -width / 2 + 0.01, 0), (depth - 0.03, width / 2 - 0.01, kick),
                  "kick_grille", DARK),
    ]
    inner_y = (-width / 2 + wall, width / 2 - wall)
    inner_z = (kick + wall, top - wall)
    divider = float(rng.uniform(0.04, 0.06))

    # compartments: (y range, z range, kind) with kind door/drawer and hinge side
    hinge_right = bool(rng.random() < 0.6)  # viewer's right is -Y: hinge at y min
    door_y = (-width / 2, width / 2)
    fronts = []
    if layout == "single":
        fronts.append(("door", door_y, (kick + gap, top - gap), inner_y, inner_z, hinge_right, 0.55))
    elif layout in ("top_freezer", "bottom_freezer", "french"):
        split_fraction = float(rng.uniform(0.25, 0.35))
        if layout == "top_freezer":
            z_split = top - split_fraction * (top - kick)
            upper_z, lower_z = (z_split + divider / 2, inner_z[1]), (inner_z[0], z_split - divider / 2)
            fronts.append(("door", door_y, (z_split + gap / 2, top - gap), inner_y, upper_z, hinge_right, 0.15))
            fronts.append(("door", door_y, (kick + gap, z_split - gap / 2), inner_y, lower_z, hinge_right, 0.8))
        else:
            z_split = kick + split_fraction * (top - kick)
            upper_z, lower_z = (z_split + divider / 2, inner_z[1]), (inner_z[0], z_split - divider / 2)
            fronts.append(("drawer", door_y, (kick + gap, z_split - gap / 2), inner_y, lower_z, None, None))
            if layout == "bottom_freezer":
                fronts.append(("door", door_y, (z_split + gap / 2, top - gap), inner_y, upper_z, hinge_right, 0.2))
            else:
                door_z = (z_split + gap / 2, top - gap)
                fronts.append(("door", (-width / 2, -gap / 2), door_z, (inner_y[0], -divider / 2), upper_z, True, 0.2))
                fronts.append(("door", (gap / 2, width / 2), door_z, (divider / 2, inner_y[1]), upper_z, False, 0.2))
        pieces.append(box_piece((0, inner_y[0], z_split - divider / 2),
                                (depth - wall, inner_y[1], z_split + divider / 2), "compartment_divider", body_rgba))
    if layout in ("side_by_side", "french"):
        y_split = float(rng.uniform(-0.1, 0.0)) * width if layout == "side_by_side" else 0.0
        z_range = (inner_z[0], inner_z[1]) if layout == "side_by_side" else (z_split + divider / 2, inner_z[1])
        pieces.append(box_piece((0, y_split - divider / 2, z_range[0]),
                                (depth - wall, y_split + divider / 2, z_range[1]), "vertical_divider", body_rgba))
        if layout == "side_by_side":
            fronts.append(("door", (-width / 2, y_split - gap / 2), (kick + gap, top - gap), (inner_y[0],
                           y_split - divider / 2), inner_z, True, 0.55))
            fronts.append(("door", (y_split + gap / 2, width / 2), (kick + gap, top - gap), (y_split + divider / 2,
                           inner_y[1]), inner_z, False, 0.55))

    style = PanelStyle(face="chamfer" if rng.random() < 0.5 else "flat", chamfer=float(rng.uniform(0.003, 0.008)))
    handle = sample_handle(rng, kinds=("bar", "pull"), weights=(0.6, 0.4), length=(0.25, 0.9), rgba=handle_rgba)
    parts = []
    bins = rng.random() < 0.7
    for kind, fy, fz, cy, cz, hinge_at_ymin, fraction in fronts:
        if kind == "drawer":
            bar = sample_handle(rng, kinds=("bar", "pull"), length=(0.3, 0.6), rgba=handle_rgba)
            parts.append(drawer_part(f"drawer_{len(parts)}", rng, fy, fz, x_front, door_t, cy, cz, depth - wall,
                                     style, bar, body_rgba, liner))
            continue
        leaf = front_leaf(fy, fz, x_front, door_t, hinge_at_ymin, gap)
        door_handle = dataclasses.replace(handle, length=min(handle.length, 0.6 * leaf.height))
        hinge_wall_v = abs((cy[0] if hinge_at_ymin else cy[1]) - leaf.frame.origin[1])
        free_wall_v = abs((cy[1] if hinge_at_ymin else cy[0]) - leaf.frame.origin[1])
        extra = _door_bins(rng, leaf, cz, free_wall_v, hinge_wall_v, liner) if bins else []
        parts.append(door_part(f"door_{len(parts)}", leaf, style, door_handle, body_rgba,
                               upper_deg=float(rng.uniform(95, 135)), height_fraction=fraction, along="s",
                               extra_pieces=extra, **sample_door_dynamics(rng)))
        shelf_front = -gap + (0.125 if extra else 0.0) + float(rng.uniform(0.015, 0.04))
        pieces += _interior(rng, cy, cz, shelf_front, depth - wall, liner)
        if fz[1] > top - 0.05:
            hinge_y = fy[0] if hinge_at_ymin else fy[1] - 0.04
            pieces.append(box_piece((x_front, hinge_y, top), (0.05, hinge_y + 0.04, height),
                                    f"hinge_cover_{len(parts)}", body_rgba))
    return assemble(name, "refrigerator", pieces, parts)


def _interior(rng, y_range, z_range, front: float, back: float, rgba):
    """Glass shelves and, in tall compartments, a crisper bin at the bottom."""
    height = z_range[1] - z_range[0]
    count = min(4, int(height // float(rng.uniform(0.25, 0.35))))
    out = []
    for k in range(1, count + 1):
        z = z_range[0] + k * height / (count + 1)
        out.append(box_piece((front, y_range[0], z - 0.003), (back, y_range[1], z + 0.003), f"shelf_{k}", GLASS))
    if height > 0.7 and rng.random() < 0.7:
        top = z_range[0] + height / (count + 1) - 0.02
        out.append(box_piece((front + 0.01, y_range[0] + 0.01, z_range[0]), (front + 0.016, y_range[1] - 0.01, top),
                             "crisper_front", rgba))
    return out
