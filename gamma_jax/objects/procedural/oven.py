"""Countertop and wall ovens for the microwave category at variety >= 1: a shell with a cooking cavity and a wire
rack, a drop-down door (hinged at its bottom edge, flaps.py) with a window and a long horizontal bar near its top
edge, and a control strip with dials (continuous "knob" links, static for evaluation) and a display: a strip above
the door across the width (wall ovens, most toaster ovens) or a panel beside it (some toaster ovens).

Real PartNet-Mobility ovens are this shape, and a network trained only on side-hinged microwave doors gets their
horizontal hinge axis wrong by about 90 deg.
"""

from __future__ import annotations

import numpy as np

from gamma_jax.objects.procedural.builder import APPLIANCE, DARK, GLASS, METAL, STEEL, assemble, box_piece
from gamma_jax.objects.procedural.flaps import flap_leaf, flap_part
from gamma_jax.objects.procedural.handles import sample_handle
from gamma_jax.objects.procedural.microwave import dial_part, shell_pieces
from gamma_jax.objects.procedural.parts import PanelStyle
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.42, 0.76), "height": (0.28, 0.62), "depth": (0.34, 0.6)}


def _rack(depth: float, y_range, z: float, shell: float, rgba) -> list:
    """A wire rack as a frame of thin bars and three cross bars (static interior detail)."""
    y0, y1 = y_range[0] + 0.005, y_range[1] - 0.005
    x0, x1 = 0.03, depth - shell - 0.01
    bar = 0.006
    pieces = [box_piece((x0, y0, z), (x0 + bar, y1, z + bar), "rack_front", rgba),
              box_piece((x1 - bar, y0, z), (x1, y1, z + bar), "rack_back", rgba),
              box_piece((x0, y0, z), (x1, y0 + bar, z + bar), "rack_side_a", rgba),
              box_piece((x0, y1 - bar, z), (x1, y1, z + bar), "rack_side_b", rgba)]
    for k in range(1, 4):
        y = y0 + k * (y1 - y0) / 4
        pieces.append(box_piece((x0, y - bar / 2, z), (x1, y + bar / 2, z + bar / 2), f"rack_bar_{k}", rgba))
    return pieces


def generate_oven(rng: np.random.Generator, name: str) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    shell = float(rng.uniform(0.01, 0.02))
    gap = float(rng.uniform(0.002, 0.004))
    foot = float(rng.uniform(0.006, 0.02))
    door_t = float(rng.uniform(0.03, 0.05))
    body_rgba = [APPLIANCE, STEEL, DARK][rng.integers(3)]
    handle = sample_handle(rng, kinds=("bar", "pull"), weights=(0.7, 0.3), length=(0.5 * width, 0.85 * width),
                           rgba=[METAL, STEEL, DARK][rng.integers(3)])
    layout = "top" if rng.random() < 0.7 else "side"
    z0, z1 = foot, foot + height
    x_front = -(gap + door_t)
    if layout == "top":
        strip = float(rng.uniform(0.05, min(0.11, 0.25 * height)))
        door_y, door_z = (-width / 2, width / 2), (z0, z1 - strip - gap / 2)
        panel_y, panel_z = (-width / 2, width / 2), (z1 - strip + gap / 2, z1)
    else:
        panel_w = float(rng.uniform(0.18, 0.28)) * width
        door_y, door_z = (-width / 2, width / 2 - panel_w - gap / 2), (z0, z1)
        panel_y, panel_z = (width / 2 - panel_w + gap / 2, width / 2), (z0, z1)
    pieces = [
        *shell_pieces(depth, width, z0, z1, shell, body_rgba),
        box_piece((x_front, panel_y[0], panel_z[0]), (0, panel_y[1], panel_z[1]), "control_panel", body_rgba),
    ]
    cavity_y = (-width / 2 + shell, width / 2 - shell)
    cavity_top = z1 - shell
    if layout == "top":
        pieces.append(box_piece((0, -width / 2 + shell, panel_z[0] - shell), (depth - shell, width / 2 - shell,
                                                                            panel_z[0]), "cavity_roof", body_rgba))
        cavity_top = panel_z[0] - shell
    else:
        divider = panel_y[0] - shell / 2
        pieces.append(box_piece((0, divider - shell / 2, z0 + shell), (depth - shell, divider + shell / 2, z1 - shell),
                                "divider", body_rgba))
        cavity_y = (cavity_y[0], divider - shell / 2)
    for k, (x, y) in enumerate([(0.03, -width / 2 + 0.03), (0.03, width / 2 - 0.05),
                                (depth - 0.05, -width / 2 + 0.03), (depth - 0.05, width / 2 - 0.05)]):
        pieces.append(box_piece((x, y, 0), (x + 0.02, y + 0.02, foot), f"foot_{k}", DARK))
    rack_z = z0 + shell + float(rng.uniform(0.3, 0.5)) * (cavity_top - z0 - shell)
    pieces += _rack(depth, cavity_y, rack_z, shell, METAL)

    leaf = flap_leaf(door_y, (door_z[0] + gap, door_z[1] - gap), x_front, door_t, "bottom", gap)
    margin = float(rng.uniform(0.03, 0.06))
    window_v = (margin, leaf.width - max(margin, 0.07))
    window_s = (margin, leaf.height - margin)
    window = leaf.frame.box((leaf.u0 - 0.0015, leaf.u0), window_v, window_s, "window", GLASS)
    style = PanelStyle(face="chamfer" if rng.random() < 0.4 else "flat", chamfer=float(rng.uniform(0.002, 0.005)))
    parts = [flap_part("door_0", leaf, style, handle, body_rgba, upper_deg=float(rng.uniform(80, 90)),
                       extra_pieces=[window], damping=float(rng.uniform(0.5, 1.5)),
                       friction=float(rng.uniform(0.02, 0.1)))]

    dial_r = float(rng.uniform(0.013, 0.022))
    n_dials = int(rng.integers(1, 4))
    pieces.append(box_piece((x_front - 0.002, panel_y[0] + 0.1 * (panel_y[1] - panel_y[0]),
                             panel_z[1] - 0.7 * (panel_z[1] - panel_z[0]) if layout == "top" else panel_z[1] - 0.1),
                            (x_front, panel_y[0] + 0.3 * (panel_y[1] - panel_y[0]),
                             panel_z[1] - 0.3 * (panel_z[1] - panel_z[0]) if layout == "top" else panel_z[1] - 0.04),
                            "display", DARK))
    for k in range(n_dials):
        if layout == "top":
            centre = (panel_y[0] + (0.45 + 0.45 * (k + 0.5) / n_dials) * (panel_y[1] - panel_y[0]),
                      (panel_z[0] + panel_z[1]) / 2)
            radius = min(dial_r, 0.4 * (panel_z[1] - panel_z[0]))
        else:
            centre = ((panel_y[0] + panel_y[1]) / 2, panel_z[1] - 0.14 - k * (panel_z[1] - panel_z[0] - 0.16) / 3)
            radius = min(dial_r, 0.35 * (panel_y[1] - panel_y[0]))
        parts.append(dial_part(f"dial_{k}", rng, centre, x_front, radius))
    return assemble(name, "microwave", pieces, parts)
