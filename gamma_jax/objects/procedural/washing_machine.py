"""Washing machines. Front loaders: a round porthole door (a 16-32-gon prism ring with a domed glass) hinged at
its side in front of a bezel, a control strip at the top with buttons, a dial and sometimes a detergent drawer.
About a quarter are top loaders: a lid over an opening in the top, hinged at the back in front of a console.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gamma_jax.objects.procedural.builder import (APPLIANCE, DARK, GLASS, METAL, STEEL, Frame, X, Y, Z, assemble,
                                                  box_piece, regular_polygon, revolute_part)
from gamma_jax.objects.procedural.fronts import drawer_part
from gamma_jax.objects.procedural.handles import bar_pieces, rod, sample_handle
from gamma_jax.objects.procedural.microwave import dial_part
from gamma_jax.objects.procedural.parts import PanelStyle, Slot, block_with_hole, panel_pieces
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.55, 0.65), "height": (0.8, 0.9), "depth": (0.5, 0.65)}


def _shell(rng, width, height, depth, rgba):
    """Sides, back, bottom and feet of the cabinet up to `height`."""
    side = float(rng.uniform(0.008, 0.015))
    foot = float(rng.uniform(0.01, 0.025))
    pieces = [
        box_piece((0, -width / 2, foot), (depth, -width / 2 + side, height), "side_a", rgba),
        box_piece((0, width / 2 - side, foot), (depth, width / 2, height), "side_b", rgba),
        box_piece((depth - side, -width / 2 + side, foot), (depth, width / 2 - side, height), "back", rgba),
        box_piece((0.02, -width / 2 + side, foot), (depth - side, width / 2 - side, foot + 0.02), "bottom", rgba),
    ]
    for k, (x, y) in enumerate([(0.03, -width / 2 + 0.03), (0.03, width / 2 - 0.07), (depth - 0.07, -width / 2 + 0.03),
                                (depth - 0.07, width / 2 - 0.07)]):
        pieces.append(box_piece((x, y, 0), (x + 0.04, y + 0.04, foot), f"foot_{k}", DARK))
    return pieces, side, foot


def _buttons(rng, y_range, z_centre, x_face, count, rgba):
    y0, y1 = y_range
    size = float(rng.uniform(0.012, 0.02))
    out = []
    for k in range(count):
        y = y0 + (k + 0.5) * (y1 - y0) / count
        out.append(box_piece((x_face - 0.003, y - size / 2, z_centre - size / 2), (x_face, y + size / 2,
                             z_centre + size / 2), f"button_{k}", rgba))
    return out


def _front_loader(rng, name, width, height, depth, rgba):
    pieces, side, foot = _shell(rng, width, height, depth, rgba)
    top_t = float(rng.uniform(0.015, 0.03))
    strip_h = float(rng.uniform(0.09, 0.15))
    strip_p = float(rng.uniform(0.0, 0.012))
    panel_t = float(rng.uniform(0.01, 0.02))
    kick_top = foot + float(rng.uniform(0.05, 0.1))
    strip_z = (height - top_t - strip_h, height - top_t)
    inner_y = (-width / 2 + side, width / 2 - side)
    pieces += [
        box_piece((-float(rng.uniform(0, 0.01)), -width / 2, height - top_t), (depth, width / 2, height), "worktop",
                  rgba),
        box_piece((0.008, inner_y[0], foot), (0.008 + panel_t, inner_y[1], kick_top), "kick_panel", rgba),
    ]
    # control strip: a detergent drawer at one end sometimes, a dial, a display and buttons toward the other end
    drawer_left = bool(rng.random() < 0.75)  # viewer's left is +Y
    far = -1.0 if drawer_left else 1.0  # direction from the drawer end toward the other end
    strip_x = (-strip_p, panel_t)
    front = Frame((0.0, 0.0, 0.0), tuple(X), tuple(Y), tuple(Z))
    dial_r = float(min(rng.uniform(0.022, 0.035), strip_h * 0.38))
    parts = []
    if rng.random() < 0.6:
        drawer_w = float(rng.uniform(0.15, 0.22))
        margin = float(rng.uniform(0.015, 0.04))
        dy = (inner_y[1] - margin - drawer_w, inner_y[1] - margin) if drawer_left else \
            (inner_y[0] + margin, inner_y[0] + margin + drawer_w)
        dz = (strip_z[0] + 0.012, strip_z[1] - 0.01)
        pieces += block_with_hole(front, strip_x, inner_y, strip_z, dy, dz, "strip", rgba)
        gap = float(rng.uniform(0.002, 0.003))
        handle = sample_handle(rng, kinds=("recessed", "pull"), weights=(0.5, 0.5), length=(0.06, 0.1), rgba=rgba)
        parts.append(drawer_part("drawer_0", rng, (dy[0] + gap, dy[1] - gap), (dz[0] + gap, dz[1] - gap), -strip_p,
                                 float(rng.uniform(0.012, 0.018)), dy, dz, float(rng.uniform(0.3, 0.42)),
                                 PanelStyle(), handle, rgba, (0.9, 0.9, 0.92, 1.0)))
        inner_edge = dy[0] if drawer_left else dy[1]
        dial_y = inner_edge + far * (dial_r + float(rng.uniform(0.02, 0.06)))
    else:
        pieces.append(front.box(strip_x, inner_y, strip_z, "strip", rgba))
        dial_y = float(rng.uniform(-0.1, 0.1))
    zc_strip = (strip_z[0] + strip_z[1]) / 2
    display = sorted((dial_y + far * (dial_r + 0.015), dial_y + far * (dial_r + 0.075)))
    pieces.append(front.box((-strip_p - 0.002, -strip_p), display, (zc_strip - 0.012, zc_strip + 0.012), "display",
                            DARK))
    buttons = sorted((dial_y + far * (dial_r + 0.09), far * (width / 2 - 0.04)))
    if buttons[1] - buttons[0] > 0.04:
        pieces += _buttons(rng, buttons, zc_strip, -strip_p, int(rng.integers(2, 6)), DARK)
    parts.append(dial_part(f"dial_{len(parts)}", rng, (dial_y, zc_strip), -strip_p, dial_r))

    # porthole: a square hole in the front panel framed by a segmented bezel ring, the drum face recessed behind
    sides = int(rng.choice([16, 20, 24, 32]))
    radius = float(rng.uniform(0.17, 0.23))
    radius = min(radius, (strip_z[0] - kick_top) / 2 - 0.03)
    zc = float(np.clip(rng.uniform(0.45, 0.55) * height, kick_top + radius + 0.03, strip_z[0] - radius - 0.03))
    yc = float(rng.uniform(-0.02, 0.02))
    bezel_t = float(rng.uniform(0.004, 0.01))
    bezel_out = radius + float(rng.uniform(0.01, 0.02))
    hole = 0.66 * bezel_out
    bezel_in = min(float(rng.uniform(0.6, 0.72)) * radius, hole - 0.005)
    pieces += block_with_hole(front, (0.0, panel_t), inner_y, (kick_top, strip_z[0]), (yc - hole, yc + hole),
                              (zc - hole, zc + hole), "front_panel", rgba)
    pieces += _ring_segments(front, (yc, zc), bezel_in, bezel_out, (-bezel_t, 0.0), 12, "bezel", STEEL)
    drum_r = min(1.45 * hole, strip_z[0] - zc - 0.01, width / 2 - side - 0.01)
    pieces.append(front.prism(np.array([yc, zc]) + regular_polygon(drum_r, sides),
                              (panel_t + float(rng.uniform(0.03, 0.08)), depth * 0.8), "drum", METAL))
    gap = float(rng.uniform(0.003, 0.005))
    ring_t = float(rng.uniform(0.03, 0.05))
    offset = float(rng.uniform(0.012, 0.025))
    hinge_left = bool(rng.random() < 0.7)
    sign = 1.0 if hinge_left else -1.0  # the hinge at +Y (viewer's left) when hinge_left
    axis_x = -(bezel_t + gap + ring_t)
    door_frame = Frame((axis_x, yc + sign * (radius + offset), zc), tuple(X), tuple(-sign * Y), tuple(Z))
    centre_v = offset + radius
    ring_rgba = [STEEL, APPLIANCE, DARK, METAL][rng.integers(4)]
    handle = sample_handle(rng, kinds=("pull", "bar"), length=(0.06, 0.12), rgba=DARK)
    chamfer = float(rng.uniform(0.004, 0.008))
    handle_v = offset + 2 * radius - chamfer - handle.section / 2 - 0.003  # on the ring's flat face, at its edge
    glass_r = min(radius * float(rng.uniform(0.62, 0.78)), radius - chamfer - handle.section - 0.02)
    door_pieces = [
        rod(door_frame, (ring_t / 2, centre_v, 0.0), "u", ring_t, radius, sides, "door_ring", ring_rgba,
            chamfer=chamfer),
        door_frame.prism(np.array([centre_v, 0.0]) + regular_polygon(glass_r, sides),
                         (-float(rng.uniform(0.01, 0.03)), ring_t + 0.001), "door_glass", GLASS, front_scale=0.72),
        door_frame.box((0.004, ring_t - 0.004), (0.0, offset + 0.035), (-0.045, 0.045), "hinge_block", DARK),
    ]
    door_pieces += bar_pieces(door_frame, handle, 0.0, (handle_v, 0.0), "s")
    upper = math.radians(float(rng.uniform(95, 140)))
    parts.append(revolute_part("door_0", "door", door_pieces, door_frame.world((0, 0, 0)), Z, -X, upper,
                               damping=float(rng.uniform(0.3, 1.2)), friction=float(rng.uniform(0.02, 0.15))))
    return assemble(name, "washing_machine", pieces, parts)


def _ring_segments(frame: Frame, centre_vs, r_in: float, r_out: float, u, count: int, name: str, rgba):
    """An annulus (not convex) as `count` convex segment prisms in the (v, s) plane over u."""
    out = []
    for k in range(count):
        a0, a1 = 2 * np.pi * k / count, 2 * np.pi * (k + 1) / count
        corners = [(r * np.cos(a), r * np.sin(a)) for r in (r_in, r_out) for a in (a0, a1)]
        pts = [(uu, centre_vs[0] + cv, centre_vs[1] + cs) for uu in u for cv, cs in corners]
        out.append(frame.hull(pts, f"{name}_{k}", rgba))
    return out


def _top_loader(rng, name, width, height, depth, rgba):
    top_z = height - float(rng.uniform(0.1, 0.16))  # the deck; only the console at the back rises to `height`
    pieces, side, foot = _shell(rng, width, top_z, depth, rgba)
    top_t = float(rng.uniform(0.015, 0.03))
    console_d = float(rng.uniform(0.1, 0.16))
    console_x = depth - console_d
    gap_c = float(rng.uniform(0.06, 0.09))
    inner_y = (-width / 2 + side, width / 2 - side)
    pieces.append(box_piece((0, inner_y[0], foot + 0.02), (0.015, inner_y[1], top_z - top_t), "front_panel", rgba))
    lid_x = (float(rng.uniform(0.025, 0.05)), console_x - gap_c)
    lid_y = (-width / 2 + float(rng.uniform(0.02, 0.04)), width / 2 - float(rng.uniform(0.02, 0.04)))
    overlap = float(rng.uniform(0.02, 0.04))
    hole_x = (lid_x[0] + overlap, lid_x[1] - overlap)
    hole_y = (lid_y[0] + overlap, lid_y[1] - overlap)
    deck_pieces = [
        box_piece((0, -width / 2, top_z - top_t), (hole_x[0], width / 2, top_z), "deck_front", rgba),
        box_piece((hole_x[1], -width / 2, top_z - top_t), (depth, width / 2, top_z), "deck_back", rgba),
        box_piece((hole_x[0], -width / 2, top_z - top_t), (hole_x[1], hole_y[0], top_z), "deck_side_a", rgba),
        box_piece((hole_x[0], hole_y[1], top_z - top_t), (hole_x[1], width / 2, top_z), "deck_side_b", rgba),
        box_piece((console_x, -width / 2, top_z), (depth, width / 2, height), "console", rgba),
    ]
    pieces += deck_pieces
    tub = Frame((0.0, 0.0, 0.0), tuple(Z), tuple(X), tuple(Y))
    tub_r = 0.5 * min(hole_x[1] - hole_x[0], hole_y[1] - hole_y[0]) - 0.005
    centre = np.array([(hole_x[0] + hole_x[1]) / 2, (hole_y[0] + hole_y[1]) / 2])
    pieces.append(tub.prism(centre + regular_polygon(tub_r, 24), (foot + 0.1, top_z - float(rng.uniform(0.12, 0.2))),
                            "tub", METAL))
    zc = (top_z + height) / 2
    dial_y = float(rng.uniform(-0.25, 0.25)) * width
    dial_r = float(min(rng.uniform(0.022, 0.035), 0.35 * (height - top_z)))
    parts = [dial_part("dial_0", rng, (dial_y, zc), console_x, dial_r)]
    button_y = (dial_y + 0.06, inner_y[1] - 0.03) if dial_y < 0 else (inner_y[0] + 0.03, dial_y - 0.06)
    pieces += _buttons(rng, button_y, zc, console_x, int(rng.integers(2, 5)), DARK)

    gap = float(rng.uniform(0.003, 0.005))
    lid_t = float(rng.uniform(0.02, 0.035))
    hinge = (lid_x[1], lid_y[0], top_z + gap + lid_t)
    lid_frame = Frame(hinge, tuple(-Z), tuple(-X), tuple(Y))
    length, span = lid_x[1] - lid_x[0], lid_y[1] - lid_y[0]
    lid_rgba = [rgba, GLASS, DARK][rng.integers(3)]
    handle = sample_handle(rng, kinds=("pull", "recessed"), weights=(0.5, 0.5), length=(0.08, 0.16), rgba=DARK)
    if handle.kind == "recessed":
        # the cup under the lid swings forward as the lid lifts: keep it inside the radius of the deck's front
        # edge about the hinge, and its lip (toward the front edge) over the opening
        deck_reach = math.hypot(lid_t + gap, length - overlap) - 0.004
        below = lid_t + handle.pocket + 0.004
        v1 = math.sqrt(deck_reach**2 - below**2) - 0.004 - 0.022
        slot = Slot((v1 - handle.slot_height, v1), (span / 2 - handle.length / 2, span / 2 + handle.length / 2),
                    pocket=handle.pocket, hook="v")
        lid_pieces = panel_pieces(lid_frame, (0.0, lid_t), (0.0, length), (0.0, span), PanelStyle(), lid_rgba,
                                  slot=slot)
    else:
        lid_pieces = panel_pieces(lid_frame, (0.0, lid_t), (0.0, length), (0.0, span), PanelStyle(), lid_rgba)
        bar = dataclasses.replace(handle, section=min(handle.section, lid_t))
        front = Frame((lid_x[0], 0.0, 0.0), tuple(X), tuple(Y), tuple(Z))
        z_bar = max(top_z + gap + lid_t / 2, top_z + gap + bar.section / 2 + 0.003)
        lid_pieces += bar_pieces(front, bar, 0.0, (0.0, z_bar), "v")
    upper = math.radians(float(rng.uniform(70, 95)))
    parts.append(revolute_part("lid_0", "lid", lid_pieces, hinge, Y, Z, upper, damping=float(rng.uniform(0.3, 1.5)),
                               friction=float(rng.uniform(0.02, 0.15))))
    return assemble(name, "washing_machine", pieces, parts)


def generate_washing_machine(rng: np.random.Generator, name: str) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    rgba = [APPLIANCE, STEEL, (0.85, 0.86, 0.88, 1.0), DARK][rng.integers(4)]
    if rng.random() < 0.25:
        return _top_loader(rng, name, width, height, depth, rgba)
    return _front_loader(rng, name, width, height, depth, rgba)
