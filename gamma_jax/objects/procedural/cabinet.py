"""Cabinets: a carcass of 1-3 columns, each a door (left/right hinged), double doors, a drawer stack, or drawers
and a door stacked; inset or overlay fronts; plinth, legs or flat base; optional worktop with overhang; shelves.

`variety` (0 = the original generator, byte for byte; see procedural.VARIETY_LEVELS) >= 1 adds, per column:
horizontally hinged doors (flaps.py) - a flip-up door or a drop-down front over a whole low column, a flap on top of
a tall column (over a door or drawers), or a drop-down front at its bottom - and drawer stacks of unequal heights
(shallow drawers over deep ones, in random ratios).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gamma_jax.objects.procedural.builder import (DARK, METAL, PAINT, STEEL, WOOD, WOOD_DARK, assemble, box_piece,
                                                  tapered_leg)
from gamma_jax.objects.procedural.flaps import flap_leaf, flap_part
from gamma_jax.objects.procedural.fronts import door_part, drawer_part, front_leaf, sample_door_dynamics
from gamma_jax.objects.procedural.handles import sample_handle
from gamma_jax.objects.procedural.parts import sample_panel_style
from gamma_jax.objects.types import ArticulatedObject

RANGES = {"width": (0.4, 1.8), "height": (0.4, 2.0), "depth": (0.3, 0.65)}
MAX_PARTS = 7
FLAP_COLUMN_PROBABILITY = 0.5  # at variety >= 1: how often a column gets a horizontally hinged door


@dataclasses.dataclass(frozen=True)
class Section:
    """One opening of a column: interior y x z ranges, what fills it, and whether each boundary is the carcass."""

    kind: str  # door | double | drawer | flap_bottom (drop-down front) | flap_top (flip-up door)
    y: tuple[float, float]
    z: tuple[float, float]
    outer_y: tuple[bool, bool]
    outer_z: tuple[bool, bool]


def _split(rng, total: float, count: int, panel: float, jitter: float = 0.3) -> list[float]:
    weights = rng.uniform(1 - jitter, 1 + jitter, size=count)
    return list((total - (count - 1) * panel) * weights / weights.sum())


def _column_sections(rng, y, outer_y, z, panel, budget: int, variety: int = 0) -> list[Section]:
    """Fill one column: door / double / drawer stack / drawers with a door, within `budget` parts (at variety >= 1
    sometimes a column with a flap, `_flap_sections`, and unequal drawer stacks)."""
    if variety >= 1 and rng.random() < FLAP_COLUMN_PROBABILITY:
        return _flap_sections(rng, y, outer_y, z, panel, budget)
    width, height = y[1] - y[0], z[1] - z[0]
    door_kind = "double" if width > 0.62 and budget >= 2 else "door"
    options = ["door", "drawers", "mixed"]
    weights = [0.35, 0.3 if height < 1.3 else 0.0, 0.35]
    if budget < 2 or height < 0.3:
        weights = [1.0, 0.0, 0.0]
    kind = str(rng.choice(options, p=np.asarray(weights) / np.sum(weights)))
    if kind == "door":
        return [Section(door_kind, y, z, outer_y, (True, True))]
    if kind == "drawers":
        n = int(rng.integers(2, 6))
        n = max(1, min(n, budget, int((height + panel) // (0.11 + panel))))
        grow = float(rng.uniform(0.0, 0.35))
        weights_z = 1.0 + grow * np.arange(n)[::-1] / max(n - 1, 1)
        if variety >= 1 and rng.random() < 0.6:
            weights_z = _unequal_drawer_weights(rng, n, height, panel)
        heights = (height - (n - 1) * panel) * weights_z / weights_z.sum()
        sections, top = [], z[1]
        for k, h in enumerate(heights):
            sections.append(Section("drawer", y, (top - h, top), outer_y, (k == n - 1, k == 0)))
            top -= h + panel
        return sections[::-1]
    n_drawers = int(rng.integers(1, 3)) if height > 0.75 and budget >= 4 else 1
    drawer_h = float(rng.uniform(0.12, 0.2))
    door_h = height - n_drawers * (drawer_h + panel)
    door_sections = 2 if door_kind == "double" else 1
    if door_h < 0.25 or budget < n_drawers + door_sections:
        return [Section(door_kind, y, z, outer_y, (True, True))]
    drawers_on_top = height < 1.2 or rng.random() < 0.5
    sections = []
    bottom = z[0]
    if drawers_on_top:
        sections.append(Section(door_kind, y, (z[0], z[0] + door_h), outer_y, (True, False)))
        bottom += door_h + panel
    for k in range(n_drawers):
        outer_z = (k == n_drawers - 1) if drawers_on_top else False
        sections.append(Section("drawer", y, (bottom, bottom + drawer_h), outer_y,
                                (not drawers_on_top and k == 0, outer_z)))
        bottom += drawer_h + panel
    if not drawers_on_top:
        sections.append(Section(door_kind, y, (bottom, z[1]), outer_y, (False, True)))
    return sections


def _unequal_drawer_weights(rng, n: int, height: float, panel: float) -> np.ndarray:
    """Relative drawer heights, top drawer first, from shallow (1) to deep (up to 3): deepest at the bottom three
    times in four, else shuffled; ratios are raised so that no drawer gets much under 11 cm."""
    ratios = np.sort(rng.choice([1.0, 1.0, 1.5, 2.0, 2.5, 3.0], size=n))
    if rng.random() < 0.25:
        rng.shuffle(ratios)
    lowest = 0.11 / max((height - (n - 1) * panel) / ratios.sum(), 1e-9)
    return np.maximum(ratios, lowest)


def _flap_sections(rng, y, outer_y, z, panel, budget: int) -> list[Section]:
    """A column with a horizontally hinged door: a flip-up or drop-down door over the whole column when it is low
    (<= 0.75 m) or the budget is 1; else a 25-55 cm flap on top (flip-up most of the time, else a bureau's drop-down)
    or a drop-down front at the bottom, and the rest of the column filled as usual. Bottom first."""
    height = z[1] - z[0]
    if height <= 0.75 or budget < 2:
        hinge = "top" if rng.random() < 0.5 else "bottom"
        return [Section(f"flap_{hinge}", y, z, outer_y, (True, True))]
    flap_h = float(rng.uniform(0.25, min(0.55, 0.45 * height)))
    if rng.random() < 0.6:
        hinge = "top" if rng.random() < 0.65 else "bottom"
        rest_z = (z[0], z[1] - flap_h - panel)
        rest = _column_sections(rng, y, outer_y, rest_z, panel, budget - 1)
        rest = [dataclasses.replace(s, outer_z=(s.outer_z[0], False)) if s.z[1] >= rest_z[1] - 1e-9 else s
                for s in rest]
        return rest + [Section(f"flap_{hinge}", y, (z[1] - flap_h, z[1]), outer_y, (False, True))]
    rest_z = (z[0] + flap_h + panel, z[1])
    rest = _column_sections(rng, y, outer_y, rest_z, panel, budget - 1)
    rest = [dataclasses.replace(s, outer_z=(False, s.outer_z[1])) if s.z[0] <= rest_z[0] + 1e-9 else s for s in rest]
    return [Section("flap_bottom", y, (z[0], z[0] + flap_h), outer_y, (True, False))] + rest


def _front_rect(section: Section, style: str, gap: float, panel: float, carcass_top_covered: bool):
    """World y, z ranges of the front covering a section: inside the opening (inset) or over half the
    surrounding panels (overlay)."""
    if style == "inset":
        return (section.y[0] + gap, section.y[1] - gap), (section.z[0] + gap, section.z[1] - gap)
    y0 = section.y[0] - (panel if section.outer_y[0] else panel / 2 - gap / 2)
    y1 = section.y[1] + (panel if section.outer_y[1] else panel / 2 - gap / 2)
    z0 = section.z[0] - (panel if section.outer_z[0] else panel / 2 - gap / 2)
    z1 = section.z[1] + (panel - (gap if carcass_top_covered else 0.0) if section.outer_z[1] else panel / 2 - gap / 2)
    return (y0, y1), (z0, z1)


def generate_cabinet(rng: np.random.Generator, name: str, variety: int = 0) -> ArticulatedObject:
    width = float(rng.uniform(*RANGES["width"]))
    height = float(rng.uniform(*RANGES["height"]))
    depth = float(rng.uniform(*RANGES["depth"]))
    panel = float(rng.uniform(0.012, 0.025))
    back_t = float(rng.uniform(0.003, 0.008))
    gap = float(rng.uniform(0.002, 0.005))
    front_t = float(rng.uniform(0.016, 0.025))
    style = "inset" if rng.random() < 0.4 else "overlay"
    body_rgba, front_rgba = [(WOOD, WOOD), (PAINT, PAINT), (WOOD_DARK, WOOD_DARK), (PAINT, WOOD)][rng.integers(4)]
    handle_rgba = [METAL, STEEL, DARK][rng.integers(3)]

    base_weights = np.array([0.45, 0.25 if height < 1.3 else 0.0, 0.3])
    base = str(rng.choice(["plinth", "legs", "flat"], p=base_weights / base_weights.sum()))
    base_range = {"plinth": (0.05, 0.11), "legs": (0.08, 0.18), "flat": (0.0, 0.0)}[base]
    base_h = float(min(rng.uniform(*base_range), 0.2 * height))
    worktop = rng.random() < 0.5
    top_t = float(rng.uniform(0.018, 0.04)) if worktop else 0.0
    z0, z1 = base_h, height - top_t
    pieces = [
        box_piece((0, -width / 2, z0), (depth, -width / 2 + panel, z1), "side_left", body_rgba),
        box_piece((0, width / 2 - panel, z0), (depth, width / 2, z1), "side_right", body_rgba),
        box_piece((0, -width / 2 + panel, z0), (depth - back_t, width / 2 - panel, z0 + panel), "bottom", body_rgba),
        box_piece((0, -width / 2 + panel, z1 - panel), (depth - back_t, width / 2 - panel, z1), "top", body_rgba),
        box_piece((depth - back_t, -width / 2 + panel, z0), (depth, width / 2 - panel, z1), "back", body_rgba),
    ]
    if worktop:
        over_front, over_side = float(rng.uniform(0.0, 0.03)), float(rng.uniform(0.0, 0.02))
        pieces.append(box_piece((-over_front - (0 if style == "inset" else gap + front_t), -width / 2 - over_side, z1),
                                (depth + float(rng.uniform(0, 0.01)), width / 2 + over_side, height), "worktop",
                                [WOOD, DARK, PAINT, WOOD_DARK][rng.integers(4)]))
    if base == "plinth":
        recess = float(rng.uniform(0.02, 0.06))
        pieces.append(box_piece((recess, -width / 2 + 0.01, 0), (depth - 0.02, width / 2 - 0.01, base_h), "plinth",
                                DARK if rng.random() < 0.5 else body_rgba))
    elif base == "legs":
        side = float(rng.uniform(0.03, 0.05))
        inset = float(rng.uniform(0.005, 0.04))
        taper = float(rng.uniform(0.55, 1.0))
        leg_rgba = handle_rgba if rng.random() < 0.3 else body_rgba
        centres = [(x, y) for y in (-width / 2 + inset + side / 2, width / 2 - inset - side / 2)
                   for x in (inset + side / 2, depth - inset - side / 2)]
        for k, centre in enumerate(centres):
            pieces.append(tapered_leg(centre, side, taper, base_h, f"leg_{k}", leg_rgba))

    # columns
    inner = (-width / 2 + panel, width / 2 - panel)
    n_cols = int(rng.integers(1, max(1, min(3, int(width // 0.38))) + 1))
    col_widths = _split(rng, inner[1] - inner[0], n_cols, panel, 0.25)
    interior_z = (z0 + panel, z1 - panel)
    sections, y = [], inner[0]
    budget = MAX_PARTS
    for c, w in enumerate(col_widths):
        if c > 0:
            pieces.append(box_piece((0, y - panel, z0 + panel), (depth - back_t, y, z1 - panel), f"divider_{c}",
                                    body_rgba))
        remaining_cols = n_cols - c - 1
        col = _column_sections(rng, (y, y + w), (c == 0, c == n_cols - 1), interior_z,
                               panel, budget - remaining_cols, variety)
        budget -= sum(2 if s.kind == "double" else 1 for s in col)
        sections.append(col)
        for a, b in zip(col[:-1], col[1:]):
            pieces.append(box_piece((0, a.y[0], a.z[1]), (depth - back_t, a.y[1], b.z[0]), f"rail_{c}_{len(pieces)}",
                                    body_rgba))
        y += w + panel

    panel_style = sample_panel_style(rng)
    handle = sample_handle(rng, weights=(0.35, 0.25, 0.25, 0.15), length=(0.1, 0.32), rgba=handle_rgba)
    horizontal_door_bar = panel_style.face != "shaker" and rng.random() < 0.25
    x_front = 0.0 if style == "inset" else -gap - front_t
    door_back = x_front + front_t
    parts = []
    for col in sections:
        for section in col:
            fy, fz = _front_rect(section, style, gap, panel, worktop)
            if section.kind == "drawer":
                parts.append(drawer_part(f"drawer_{len(parts)}", rng, fy, fz, x_front, front_t, section.y, section.z,
                                         depth - back_t, panel_style, handle, front_rgba, body_rgba))
                continue
            if section.kind.startswith("flap_"):
                leaf = flap_leaf(fy, fz, x_front, front_t, section.kind.removeprefix("flap_"), gap)
                parts.append(flap_part(f"door_{len(parts)}", leaf, panel_style, handle, front_rgba,
                                       upper_deg=float(rng.uniform(75, 90)), **sample_door_dynamics(rng)))
                pieces += _shelves(rng, section, max(door_back, 0.0), depth - back_t, 0.0, body_rgba)
                continue
            leaves = [(fy, bool(rng.random() < 0.5))]
            if section.kind == "double":
                mid = (fy[0] + fy[1]) / 2
                leaves = [((fy[0], mid - gap / 2), True), ((mid + gap / 2, fy[1]), False)]
            tall_fraction = (1.0 - fz[0]) / (fz[1] - fz[0]) if fz[1] - fz[0] > 1.0 else None
            if not section.outer_z[0] and section.outer_z[1]:
                fraction = 0.15  # a door above drawers: handle low
            else:
                fraction = tall_fraction if tall_fraction is not None else float(rng.uniform(0.75, 0.9))
            for leaf_y, hinge_at_ymin in leaves:
                outer = section.outer_y[0] if hinge_at_ymin else section.outer_y[1]
                upper = float(rng.uniform(90, 135)) if outer else 90.0
                leaf = front_leaf(leaf_y, fz, x_front, front_t, hinge_at_ymin, gap)
                parts.append(door_part(f"door_{len(parts)}", leaf, panel_style, handle, front_rgba, upper_deg=upper,
                                       height_fraction=fraction, along="v" if horizontal_door_bar else "s",
                                       **sample_door_dynamics(rng)))
            pieces += _shelves(rng, section, max(door_back, 0.0), depth - back_t, handle.pocket + 0.006
                               if handle.kind == "recessed" else 0.0, body_rgba)
    return assemble(name, "cabinet", pieces, parts)


def _shelves(rng, section: Section, door_back: float, back: float, pocket: float, rgba) -> list:
    """Static shelves in a door section, set back behind the closed door (and its recessed-pull pocket)."""
    height = section.z[1] - section.z[0]
    count = min(3, int(height // float(rng.uniform(0.28, 0.42))))
    thickness = float(rng.uniform(0.012, 0.02))
    front = door_back + float(rng.uniform(0.015, 0.05)) + pocket
    out = []
    for k in range(1, count + 1):
        zc = section.z[0] + k * height / (count + 1)
        out.append(box_piece((front, section.y[0], zc - thickness / 2), (back, section.y[1], zc + thickness / 2),
                             f"shelf_{k}", rgba))
    return out if back - front > 0.1 else []


