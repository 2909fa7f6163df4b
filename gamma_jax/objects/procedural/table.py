"""Tables and desks: a top over an apron frame holding 1-3 drawers, standing on four legs, two panel ends or a
central pedestal column; about 30% are desks with a side cabinet (a door, sometimes a drawer above it) under one end.
"""

from __future__ import annotations

import numpy as np

from gamma_jax.objects.procedural.builder import (DARK, METAL, PAINT, STEEL, WOOD, WOOD_DARK, assemble, box_piece,
                                                  front_frame, tapered_leg)
from gamma_jax.objects.procedural.fronts import door_part, drawer_part, front_leaf, sample_door_dynamics
from gamma_jax.objects.procedural.handles import rod, sample_handle
from gamma_jax.objects.procedural.parts import sample_panel_style
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.8, 1.8), "depth": (0.5, 0.9), "height": (0.7, 0.78), "top_thickness": (0.018, 0.04)}


def _leg(kind: str, taper: float, x, y, side, height, name, rgba):
    """A straight, tapered or round (12-gon) leg with its top face's corner at (x, y)."""
    cx, cy = x + side / 2, y + side / 2
    if kind == "round":
        return rod(front_frame(), (cx, cy, height / 2), "s", height, side / 2, 12, name, rgba)
    return tapered_leg((cx, cy), side, 1.0 if kind == "straight" else taper, height, name, rgba)


def _side_cabinet(rng, y_range, x_range, z_top, outer_at_ymin: bool, rgba, front_rgba, handle, style, parts):
    """A pedestal cabinet from the floor to under the top: carcass pieces; its door (and drawer) go into `parts`."""
    panel = float(rng.uniform(0.015, 0.022))
    plinth = float(rng.uniform(0.03, 0.08))
    gap = float(rng.uniform(0.002, 0.004))
    front_t = float(rng.uniform(0.016, 0.022))
    (y0, y1), (x0, x1) = y_range, x_range
    pieces = [
        box_piece((x0, y0, 0), (x1, y0 + panel, z_top), "cabinet_side_a", rgba),
        box_piece((x0, y1 - panel, 0), (x1, y1, z_top), "cabinet_side_b", rgba),
        box_piece((x0 + float(rng.uniform(0.02, 0.05)), y0 + panel, 0), (x1 - 0.01, y1 - panel, plinth),
                  "cabinet_plinth", DARK),
        box_piece((x0, y0 + panel, plinth), (x1 - 0.006, y1 - panel, plinth + panel), "cabinet_bottom", rgba),
        box_piece((x0, y0 + panel, z_top - panel), (x1 - 0.006, y1 - panel, z_top), "cabinet_top", rgba),
        box_piece((x1 - 0.006, y0 + panel, plinth), (x1, y1 - panel, z_top), "cabinet_back", rgba),
    ]
    inner_y = (y0 + panel, y1 - panel)
    door_z = (plinth + panel, z_top - panel)
    if door_z[1] - door_z[0] > 0.5 and rng.random() < 0.5:
        drawer_h = float(rng.uniform(0.12, 0.17))
        dz = (door_z[1] - drawer_h, door_z[1])
        door_z = (door_z[0], dz[0] - panel)
        pieces.append(box_piece((x0, inner_y[0], door_z[1]), (x1 - 0.006, inner_y[1], dz[0]), "cabinet_rail", rgba))
        parts.append(drawer_part(f"drawer_{len(parts)}", rng, (inner_y[0] + gap, inner_y[1] - gap),
                                 (dz[0] + gap, dz[1] - gap), x0, front_t, inner_y, dz, x1 - 0.006, style, handle,
                                 front_rgba, rgba))
    leaf = front_leaf((inner_y[0] + gap, inner_y[1] - gap), (door_z[0] + gap, door_z[1] - gap), x0, front_t,
                      outer_at_ymin, gap)
    parts.append(door_part(f"door_{len(parts)}", leaf, style, handle, front_rgba, upper_deg=float(rng.uniform(90, 135)),
                           height_fraction=0.85, along="s", **sample_door_dynamics(rng)))
    zc = (door_z[0] + door_z[1]) / 2
    pocket = handle.pocket + 0.01 if handle.kind == "recessed" else 0.0
    pieces.append(box_piece((x0 + front_t + 0.02 + pocket, inner_y[0], zc - 0.008),
                            (x1 - 0.006, inner_y[1], zc + 0.008), "cabinet_shelf", rgba))
    return pieces


def generate_table(rng: np.random.Generator, name: str) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    height = float(rng.uniform(*RANGES["height"]))
    top_t = float(rng.uniform(*RANGES["top_thickness"]))
    wood, front_rgba = [(WOOD, WOOD), (WOOD_DARK, WOOD_DARK), (PAINT, PAINT), (PAINT, WOOD)][rng.integers(4)]
    leg_rgba = wood if rng.random() < 0.7 else [METAL, DARK, STEEL][rng.integers(3)]
    under = height - top_t
    pieces = [box_piece((0, -width / 2, under), (depth, width / 2, height), "top", wood)]
    apron_h = float(rng.uniform(0.1, 0.16))
    apron_t = float(rng.uniform(0.018, 0.025))
    inset = float(rng.uniform(0.02, 0.07))
    support = str(rng.choice(["legs", "panels", "pedestal"], p=[0.55, 0.25, 0.2]))
    cabinet_side = 0
    if support != "pedestal" and width > 0.9 and rng.random() < 0.4:
        cabinet_side = 1 if rng.random() < 0.5 else -1
    leg = float(rng.uniform(0.04, 0.08)) if support == "legs" else float(rng.uniform(0.025, 0.05))
    leg_kind = str(rng.choice(["straight", "tapered", "round"]))
    taper = float(rng.uniform(0.55, 0.8))
    apron_x = (inset + (leg - apron_t) / 2 if support == "legs" else inset, 0.0)
    apron_x = (apron_x[0], apron_x[0] + apron_t)
    back_x = (depth - apron_x[1], depth - apron_x[0])
    z_apron = (under - apron_h, under)

    # the span between supports that holds the front apron and its drawers
    end_support = leg if support != "pedestal" else 0.0
    span = [-width / 2 + inset + end_support, width / 2 - inset - end_support]
    parts = []
    handle = sample_handle(rng, weights=(0.3, 0.2, 0.35, 0.15), length=(0.08, 0.2),
                           rgba=[METAL, STEEL, DARK, WOOD_DARK][rng.integers(4)])
    style = sample_panel_style(rng, faces=("flat", "chamfer"), weights=(0.6, 0.4))
    if cabinet_side:
        cab_w = float(rng.uniform(0.35, 0.5))
        over = float(rng.uniform(0.0, 0.03))
        y_out = cabinet_side * (width / 2 - over)
        cab_y = tuple(sorted((y_out, y_out - cabinet_side * cab_w)))
        pieces += _side_cabinet(rng, cab_y, (inset * 0.5, depth - inset * 0.5), under, cabinet_side > 0, wood,
                                front_rgba, handle, style, parts)
        if cabinet_side > 0:
            span[1] = cab_y[0]
        else:
            span[0] = cab_y[1]
    for end, sign in ((0, -1), (1, 1)):
        if sign == cabinet_side:
            continue
        y_edge = sign * (width / 2 - inset)
        y_leg = (y_edge - leg, y_edge) if sign > 0 else (y_edge, y_edge + leg)
        if support == "legs":
            for x, tag in ((inset, "front"), (depth - inset - leg, "back")):
                pieces.append(_leg(leg_kind, taper, x, y_leg[0], leg, under, f"leg_{tag}_{end}", leg_rgba))
        elif support == "panels":
            pieces.append(box_piece((inset, y_leg[0], 0), (depth - inset, y_leg[1], under), f"panel_end_{end}",
                                    leg_rgba))
        # side apron
        pieces.append(box_piece((apron_x[1], y_leg[0] if sign < 0 else y_leg[1] - apron_t, z_apron[0]),
                                (back_x[0], (y_leg[0] + apron_t) if sign < 0 else y_leg[1], z_apron[1]),
                                f"apron_side_{end}", wood))
    if support == "pedestal":  # one central column with a cross foot, or two end columns (trestle) on long feet
        column = float(rng.uniform(0.08, 0.16))
        foot_l = float(rng.uniform(0.7, 0.9)) * depth
        foot_h = float(rng.uniform(0.025, 0.05))
        centres = [0.0] if width < 1.1 else [-(width / 2 - inset - float(rng.uniform(0.1, 0.25))), 0.0]
        if len(centres) == 2:
            centres[1] = -centres[0]
        for k, yc in enumerate(centres):
            pieces += [
                box_piece((depth / 2 - column / 2, yc - column / 2, foot_h), (depth / 2 + column / 2, yc + column / 2,
                          z_apron[0]), f"pedestal_column_{k}", leg_rgba),
                box_piece((depth / 2 - foot_l / 2, yc - 0.04, 0), (depth / 2 + foot_l / 2, yc + 0.04, foot_h),
                          f"pedestal_foot_{k}", leg_rgba),
            ]
        if len(centres) == 1:
            half = min(0.35 * width, foot_l / 2)
            pieces.append(box_piece((depth / 2 - 0.04, -half, 0), (depth / 2 + 0.04, half, foot_h), "pedestal_foot_y",
                                    leg_rgba))
        else:
            pieces.append(box_piece((depth / 2 - 0.02, centres[0], z_apron[0] - 0.2), (depth / 2 + 0.02, centres[1],
                                    z_apron[0] - 0.14), "stretcher", leg_rgba))
        pieces.append(box_piece((apron_x[1], -width / 2 + inset, z_apron[0] - 0.02),
                                (back_x[0], width / 2 - inset, z_apron[0]), "pedestal_cleat", leg_rgba))
    pieces.append(box_piece((back_x[0], span[0], z_apron[0]), (back_x[1], span[1], z_apron[1]), "apron_back", wood))

    # front apron with 1-3 drawer openings
    span_w = span[1] - span[0]
    n = int(rng.integers(1, 4))
    n = max(1, min(n, int(span_w // 0.3)))
    stile = float(rng.uniform(0.03, 0.08))
    edge = min(float(rng.uniform(0.02, 0.1)), 0.12 * span_w)
    opening_w = min((span_w - 2 * edge - (n - 1) * stile) / n, float(rng.uniform(0.35, 0.6)))
    total = n * opening_w + (n - 1) * stile
    y = span[0] + (span_w - total) / 2
    rail = float(rng.uniform(0.012, 0.02))
    opening_z = (z_apron[0] + rail, z_apron[1] - 0.003)
    gap = float(rng.uniform(0.002, 0.004))
    front_t = float(rng.uniform(0.016, apron_t))
    cursor = span[0]
    for k in range(n):
        oy = (y, y + opening_w)
        pieces.append(box_piece((apron_x[0], cursor, z_apron[0]), (apron_x[1], oy[0], z_apron[1]), f"apron_front_{k}",
                                wood))
        pieces.append(box_piece((apron_x[0], oy[0], z_apron[0]), (apron_x[1], oy[1], opening_z[0]), f"apron_rail_{k}",
                                wood))
        runner_z = (opening_z[0] - 0.012, opening_z[0] + 0.002)
        for side, ry in (("a", (oy[0] - 0.004, oy[0] + 0.02)), ("b", (oy[1] - 0.02, oy[1] + 0.004))):
            pieces.append(box_piece((apron_x[1], ry[0], runner_z[0]), (back_x[0], ry[1], runner_z[1]),
                                    f"runner_{k}{side}", wood))
        parts.append(drawer_part(f"drawer_{len(parts)}", rng, (oy[0] + gap, oy[1] - gap),
                                 (opening_z[0] + gap, opening_z[1] - gap), apron_x[0], front_t, oy, opening_z,
                                 back_x[0], style, handle, front_rgba, wood))
        cursor = oy[1]
        y = oy[1] + stile
    pieces.append(box_piece((apron_x[0], cursor, z_apron[0]), (apron_x[1], span[1], z_apron[1]), f"apron_front_{n}",
                            wood))
    return assemble(name, "table", pieces, parts)

