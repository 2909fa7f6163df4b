"""Microwave ovens: a shell with a cooking cavity, a side-hinged door over 70-80% of the front (hinged on the
viewer's left, +Y, most of the time), a control panel with buttons, display and sometimes a dial (a knob link).
At variety >= 1 (procedural.VARIETY_LEVELS) half of the objects are ovens with a drop-down door instead (oven.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gamma_jax.objects.procedural.builder import (APPLIANCE, DARK, GLASS, METAL, STEEL, Frame, X, Z, assemble,
                                                  box_piece, continuous_part, regular_polygon)
from gamma_jax.objects.procedural.fronts import door_part, front_leaf
from gamma_jax.objects.procedural.handles import rod, sample_handle
from gamma_jax.objects.procedural.parts import PanelStyle
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.42, 0.6), "height": (0.25, 0.38), "depth": (0.3, 0.45)}
OVEN_PROBABILITY = 0.5  # at variety >= 1



def shell_pieces(depth: float, width: float, z0: float, z1: float, shell: float, rgba) -> list:
    """The five walls of a box-shaped appliance body open at its front (x = 0): bottom, top, both sides, back."""
    return [
        box_piece((0, -width / 2, z0), (depth, width / 2, z0 + shell), "bottom", rgba),
        box_piece((0, -width / 2, z1 - shell), (depth, width / 2, z1), "top", rgba),
        box_piece((0, -width / 2, z0 + shell), (depth, -width / 2 + shell, z1 - shell), "side_a", rgba),
        box_piece((0, width / 2 - shell, z0 + shell), (depth, width / 2, z1 - shell), "side_b", rgba),
        box_piece((depth - shell, -width / 2 + shell, z0 + shell), (depth, width / 2 - shell, z1 - shell), "back",
                  rgba),
    ]

def control_panel_pieces(rng, y_range, z_range, x_face: float, with_dial: bool, rgba):
    """Buttons (small boxes standing 2-4 mm proud), a display, and where the dial goes (centre or None)."""
    y0, y1 = y_range
    z0, z1 = z_range
    width, height = y1 - y0, z1 - z0
    pieces = [box_piece((x_face - 0.002, y0 + 0.15 * width, z1 - 0.16 * height), (x_face, y1 - 0.15 * width,
                        z1 - 0.06 * height), "display", DARK)]
    rows, cols = int(rng.integers(2, 5)), int(rng.integers(2, 4))
    button = min(0.8 * width / cols, 0.022)
    proud = float(rng.uniform(0.002, 0.004))
    grid_top = z1 - 0.22 * height
    grid_bottom = z0 + (0.45 if with_dial else 0.2) * height
    pitch = (grid_top - grid_bottom) / rows
    for r in range(rows):
        for c in range(cols):
            yc = y0 + (c + 0.5) * width / cols
            zc = grid_top - (r + 0.5) * pitch
            h = min(0.7 * pitch, 0.014)
            pieces.append(box_piece((x_face - proud, yc - button / 2, zc - h / 2),
                                    (x_face, yc + button / 2, zc + h / 2), f"button_{r}_{c}", rgba))
    dial_centre = ((y0 + y1) / 2, z0 + 0.24 * height) if with_dial else None
    return pieces, dial_centre


def dial_part(name: str, rng, centre_yz, x_face: float, radius: float, parent: str = "body", rgba=STEEL):
    """A turning dial (continuous revolute about -X) standing off the face at x_face."""
    frame = Frame((x_face, centre_yz[0], centre_yz[1]), tuple(X), (0.0, 1.0, 0.0), tuple(Z))
    depth = float(rng.uniform(0.012, 0.022))
    sides = int(rng.choice([16, 24, 32]))
    pieces = [rod(frame, (-depth / 2, 0.0, 0.0), "u", depth, radius, sides, "dial", rgba, chamfer=0.003),
              frame.box((-depth - 0.004, -depth), (-0.003, 0.003), (radius * 0.2, radius * 0.85), "dial_mark", DARK)]
    return continuous_part(name, "knob", pieces, (x_face, centre_yz[0], centre_yz[1]), -X, parent=parent)


def generate_microwave(rng: np.random.Generator, name: str, variety: int = 0) -> ArticulatedObject:
    """A microwave; at variety >= 1 half of the objects are drop-down-door ovens instead (oven.py)."""
    if variety >= 1 and rng.random() < OVEN_PROBABILITY:
        from gamma_jax.objects.procedural.oven import generate_oven  # oven.py imports dial_part from here

        return generate_oven(rng, name)
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    shell = float(rng.uniform(0.008, 0.018))
    gap = float(rng.uniform(0.002, 0.004))
    foot = float(rng.uniform(0.006, 0.015))
    handle = sample_handle(rng, kinds=("bar", "pull", "recessed"), weights=(0.5, 0.25, 0.25),
                           length=(0.12, 0.7 * height), rgba=[METAL, STEEL, DARK][rng.integers(3)])
    door_t = float(rng.uniform(0.046, 0.056)) if handle.kind == "recessed" else float(rng.uniform(0.025, 0.045))
    if handle.kind == "recessed":  # a short slot whose pocket lies inside the thick door
        handle = dataclasses.replace(handle, length=float(rng.uniform(0.07, 0.1)),
                                     pocket=min(handle.pocket, door_t - 0.016))
    body_rgba = [APPLIANCE, STEEL, DARK][rng.integers(3)]
    hinge_left = bool(rng.random() < 0.85)  # viewer's left is +Y: hinge at y max
    door_fraction = float(rng.uniform(0.7, 0.8))
    z0, z1 = foot, foot + height
    x_front = -(gap + door_t)
    panel_w = width * (1 - door_fraction)
    if hinge_left:
        door_y, panel_y = (-width / 2 + panel_w + gap / 2, width / 2), (-width / 2, -width / 2 + panel_w - gap / 2)
    else:
        door_y, panel_y = (-width / 2, width / 2 - panel_w - gap / 2), (width / 2 - panel_w + gap / 2, width / 2)
    divider_y = panel_y[1] if hinge_left else panel_y[0]
    pieces = [
        *shell_pieces(depth, width, z0, z1, shell, body_rgba),
        box_piece((0, divider_y - shell / 2, z0 + shell), (depth - shell, divider_y + shell / 2, z1 - shell),
                  "divider", body_rgba),
        box_piece((x_front, panel_y[0], z0), (0, panel_y[1], z1), "control_panel", body_rgba),
    ]
    for k, (x, y) in enumerate([(0.03, -width / 2 + 0.03), (0.03, width / 2 - 0.05), (depth - 0.05, -width / 2 + 0.03),
                                (depth - 0.05, width / 2 - 0.05)]):
        pieces.append(box_piece((x, y, 0), (x + 0.02, y + 0.02, foot), f"foot_{k}", DARK))
    cavity_y = (-width / 2 + shell, divider_y - shell / 2) if not hinge_left else (divider_y + shell / 2,
                                                                                 width / 2 - shell)
    table_r = 0.5 * min(cavity_y[1] - cavity_y[0], depth - shell) - 0.02
    if table_r > 0.06:
        floor = Frame((0.0, 0.0, z0 + shell), tuple(Z), tuple(X), (0.0, 1.0, 0.0))
        centre = np.array([depth / 2, (cavity_y[0] + cavity_y[1]) / 2])
        pieces.append(floor.prism(centre + regular_polygon(table_r, 24), (0.008, 0.014), "turntable", GLASS))
        pieces.append(floor.prism(centre + regular_polygon(0.03, 8), (0.0, 0.008), "turntable_hub", DARK))
    with_dial = bool(rng.random() < 0.4)
    panel_pieces_, dial_centre = control_panel_pieces(rng, panel_y, (z0, z1), x_front, with_dial, DARK)
    pieces += panel_pieces_

    leaf = front_leaf(door_y, (z0 + gap, z1 - gap), x_front, door_t, not hinge_left, gap)
    margin = float(rng.uniform(0.035, 0.06))
    handle_reach = handle.length + 0.05 if handle.kind == "recessed" else 0.09
    window_v = (margin, leaf.width - max(margin, handle_reach))
    window_s = (margin, leaf.height - margin)
    window = leaf.frame.box((leaf.u0 - 0.0015, leaf.u0), window_v, window_s, "window", GLASS)
    style = PanelStyle(face="chamfer" if rng.random() < 0.4 else "flat", chamfer=float(rng.uniform(0.002, 0.005)))
    part = door_part("door_0", leaf, style, handle, body_rgba, upper_deg=float(rng.uniform(90, 120)),
                     height_fraction=0.5, along="s", extra_pieces=[window], inside_pocket=True,
                     damping=float(rng.uniform(0.3, 1.0)), friction=float(rng.uniform(0.02, 0.1)))
    parts = [part]
    if dial_centre is not None:
        parts.append(dial_part("dial_0", rng, dial_centre, x_front, float(rng.uniform(0.015, 0.024))))
    return assemble(name, "microwave", pieces, parts)
