"""Moving parts: hinged leaves, drawers, recessed pulls, and the clearance rule that lets doors swing freely.

A hinged leaf is laid out in a `Frame` whose origin is on the hinge axis, u into the object, v from the hinge toward
the free edge, s along the axis. Every point of the leaf that sits behind the axis plane (u > 0) is kept inside the
cylinder of radius `reach` about the axis (the free edge's back corner is bevelled off when needed), so a leaf whose
free-side neighbour starts at distance `reach` + margin never hits it while it swings (a real door's back bevel).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gamma_jax.objects.procedural.builder import Frame
from gamma_jax.objects.procedural.handles import HandleStyle, handle_pieces
from gamma_jax.objects.types import Piece

FACE_STYLES = ("flat", "chamfer", "shaker")


@dataclasses.dataclass(frozen=True)
class PanelStyle:
    """Front face of a door or drawer: flat, chamfered edges, or shaker (frame around a recessed centre)."""

    face: str = "flat"
    chamfer: float = 0.0
    stile: float = 0.06
    recess: float = 0.006


def sample_panel_style(rng: np.random.Generator, faces=FACE_STYLES, weights=(0.45, 0.3, 0.25)) -> PanelStyle:
    weights = np.asarray(weights[: len(faces)], np.float64)
    face = str(rng.choice(list(faces), p=weights / weights.sum()))
    return PanelStyle(face=face, chamfer=float(rng.uniform(0.002, 0.007)) if face == "chamfer" else 0.0,
                      stile=float(rng.uniform(0.045, 0.08)), recess=float(rng.uniform(0.004, 0.008)))


@dataclasses.dataclass(frozen=True)
class Slot:
    """A recessed finger pull: an opening over local ranges v x s in the panel's front, with a pocket of depth
    `pocket` behind a lip. `hook` is the local axis ('s' or 'v') the finger hooks along (always toward +).
    `pocket_kind`: "behind" (a closed cup behind the panel), "inside" (within a thick panel) or "open" (no cup:
    the finger reaches into the drawer box behind the front)."""

    v: tuple[float, float]
    s: tuple[float, float]
    pocket: float
    lip: float = 0.022
    hook: str = "s"
    pocket_kind: str = "behind"


def slot_for(style: HandleStyle, centre_vs, along: str = "v", hook: str = "s") -> Slot:
    """The slot of a recessed handle style centred at (v, s), long along `along`."""
    v, s = centre_vs
    half_long, half_short = style.length / 2, style.slot_height / 2
    if along == "v":
        return Slot((v - half_long, v + half_long), (s - half_short, s + half_short), style.pocket, hook=hook)
    return Slot((v - half_short, v + half_short), (s - half_long, s + half_long), style.pocket, hook=hook)


def reach_clipped_block(frame: Frame, u, v, s, reach: float, chamfer: float, name: str, rgba) -> Piece:
    """A block (chamfered front when chamfer > 0) with its parts behind the axis plane kept within `reach`."""
    c = min(chamfer, 0.45 * (u[1] - u[0]), 0.45 * (v[1] - v[0]), 0.45 * (s[1] - s[0])) if chamfer > 0 else 0.0
    levels = [(u[0], c), (u[0] + c, 0.0), (u[1], 0.0)] if c > 0 else [(u[0], 0.0), (u[1], 0.0)]
    clipped = False
    pts = []
    for uu, inset in levels:
        v_hi = v[1] - inset
        if uu > 0 and math.hypot(uu, v_hi) > reach:
            v_hi = math.sqrt(max(reach**2 - uu**2, 0.0))
            clipped = True
        for vv in (v[0] + inset, max(v_hi, v[0] + inset + 1e-4)):
            for ss in (s[0] + inset, s[1] - inset):
                pts.append((uu, vv, ss))
    if clipped:
        u_edge = math.sqrt(max(reach**2 - v[1] ** 2, 0.0))
        if u[0] < u_edge < u[1]:
            pts += [(u_edge, v[1], s[0]), (u_edge, v[1], s[1])]
    if not clipped and c == 0:
        return frame.box(u, v, s, name, rgba)
    return frame.hull(pts, name, rgba)


def block_with_hole(frame: Frame, u, v, s, hole_v, hole_s, name: str, rgba, reach: float = math.inf) -> list[Piece]:
    """The block u x v x s minus a through-hole hole_v x hole_s along u (up to four blocks)."""
    out = []
    if hole_s[0] - s[0] > 1e-4:
        out.append(reach_clipped_block(frame, u, v, (s[0], hole_s[0]), reach, 0.0, f"{name}_below", rgba))
    if s[1] - hole_s[1] > 1e-4:
        out.append(reach_clipped_block(frame, u, v, (hole_s[1], s[1]), reach, 0.0, f"{name}_above", rgba))
    if hole_v[0] - v[0] > 1e-4:
        out.append(reach_clipped_block(frame, u, (v[0], hole_v[0]), hole_s, reach, 0.0, f"{name}_side_a", rgba))
    if v[1] - hole_v[1] > 1e-4:
        out.append(reach_clipped_block(frame, u, (hole_v[1], v[1]), hole_s, reach, 0.0, f"{name}_side_b", rgba))
    return out


def _pocket_region(slot: Slot):
    if slot.hook == "s":
        return slot.v, (slot.s[0], slot.s[1] + slot.lip)
    return (slot.v[0], slot.v[1] + slot.lip), slot.s


def _renamed(pieces, old: str, new: str) -> list[Piece]:
    return [dataclasses.replace(p, name=new) if p.name == old else p for p in pieces]


def _slotted_panel(frame, u, v, s, slot: Slot, reach, name, rgba) -> list[Piece]:
    """Panel with a finger slot; the block on the hook side of the slot is the lip (`pull_lip`) the gripper closes
    on, with a closed pocket (`pocket_*`) behind it, either behind the panel or inside a thick panel."""
    wall = 0.004
    pv, ps = _pocket_region(slot)
    lip_name = f"{name}_above" if slot.hook == "s" else f"{name}_side_b"
    if slot.pocket_kind == "inside":
        lip_t = u[1] - u[0] - slot.pocket - wall
        if lip_t < 0.01:
            raise ValueError(f"panel {name!r}: {u[1] - u[0]:.3f} m too thin for an inside pocket of {slot.pocket:.3f}")
        front, middle = (u[0], u[0] + lip_t), (u[0] + lip_t, u[0] + lip_t + slot.pocket)
        pieces = _renamed(block_with_hole(frame, front, v, s, slot.v, slot.s, name, rgba, reach), lip_name, "pull_lip")
        pieces += [dataclasses.replace(p, name=f"pocket_wall_{k}")
                   for k, p in enumerate(block_with_hole(frame, middle, v, s, pv, ps, name, rgba, reach))]
        pieces.append(reach_clipped_block(frame, (middle[1], u[1]), v, s, reach, 0.0, f"{name}_back", rgba))
        return pieces
    pieces = _renamed(block_with_hole(frame, u, v, s, slot.v, slot.s, name, rgba, reach), lip_name, "pull_lip")
    if slot.pocket_kind == "open":
        return pieces
    cup = (u[1], u[1] + slot.pocket)
    outer_v, outer_s = (pv[0] - wall, pv[1] + wall), (ps[0] - wall, ps[1] + wall)
    pieces += [
        frame.box(cup, (outer_v[0], pv[0]), outer_s, "pocket_wall_0", rgba),
        frame.box(cup, (pv[1], outer_v[1]), outer_s, "pocket_wall_1", rgba),
        frame.box(cup, pv, (outer_s[0], ps[0]), "pocket_wall_2", rgba),
        frame.box(cup, pv, (ps[1], outer_s[1]), "pocket_wall_3", rgba),
        frame.box((cup[1], cup[1] + wall), outer_v, outer_s, "pocket_back", rgba),
    ]
    return pieces


def panel_pieces(frame: Frame, u, v, s, style: PanelStyle, rgba, *, reach: float = math.inf,
                 slot: Slot | None = None, name: str = "panel") -> list[Piece]:
    """A door/drawer front over local ranges (front face at u[0]), in the given face style, optionally cut by a
    recessed-pull `slot` (slotted panels are flat) and kept within `reach` of a hinge axis at the frame origin."""
    if slot is not None:
        return _slotted_panel(frame, u, v, s, slot, reach, name, rgba)
    if style.face == "shaker" and min(v[1] - v[0], s[1] - s[0]) > 2.5 * style.stile:
        w = style.stile
        recess = min(style.recess, 0.4 * (u[1] - u[0]))
        return [
            reach_clipped_block(frame, u, (v[0], v[0] + w), s, reach, 0.0, f"{name}_stile_a", rgba),
            reach_clipped_block(frame, u, (v[1] - w, v[1]), s, reach, 0.0, f"{name}_stile_b", rgba),
            reach_clipped_block(frame, u, (v[0] + w, v[1] - w), (s[0], s[0] + w), reach, 0.0, f"{name}_rail_a", rgba),
            reach_clipped_block(frame, u, (v[0] + w, v[1] - w), (s[1] - w, s[1]), reach, 0.0, f"{name}_rail_b", rgba),
            reach_clipped_block(frame, (u[0] + recess, u[1]), (v[0] + w, v[1] - w), (s[0] + w, s[1] - w), reach,
                                0.0, f"{name}_centre", rgba),
        ]
    return [reach_clipped_block(frame, u, v, s, reach, style.chamfer, name, rgba)]


@dataclasses.dataclass(frozen=True)
class Leaf:
    """A hinged leaf's layout: frame on the hinge axis, leaf over u=(u0, u0+thickness), v=(0, width), s=(0, height);
    `reach` the free-side clearance radius."""

    frame: Frame
    width: float
    height: float
    thickness: float
    u0: float
    reach: float


def leaf_pieces(leaf: Leaf, style: PanelStyle, handle: HandleStyle | None, handle_vs, rgba, *,
                along: str = "s", inside_pocket: bool = False) -> list[Piece]:
    """Panel plus handle (bar along `along`) of a hinged leaf; a recessed handle becomes a horizontal slot cut into
    the (flat) panel, its pocket behind the leaf at least 3 cm from the free edge so it stays within reach."""
    u = (leaf.u0, leaf.u0 + leaf.thickness)
    slot = None
    if handle is not None and handle.kind == "recessed":
        slot = dataclasses.replace(slot_for(handle, handle_vs, along="v", hook="s"),
                                   pocket_kind="inside" if inside_pocket else "behind")
    pieces = panel_pieces(leaf.frame, u, (0.0, leaf.width), (0.0, leaf.height), style, rgba, reach=leaf.reach,
                          slot=slot)
    if handle is not None and handle.kind != "recessed":
        pieces += handle_pieces(leaf.frame, handle, leaf.u0, handle_vs, along)
    return pieces


def door_handle_position(leaf: Leaf, style: PanelStyle, handle: HandleStyle, height_fraction: float,
                         along: str = "s"):
    """(v, s) of a door handle near the free edge (on the stile of shaker doors) at a fraction of the height; a bar
    runs along `along`, a recessed slot always runs along v."""
    if handle.kind == "knob":
        margin, half_s = handle.diameter / 2 + 0.015, handle.diameter / 2
    elif handle.kind == "recessed":
        margin, half_s = handle.length / 2 + 0.035, handle.slot_height / 2 + 0.03
    elif along == "v":
        margin, half_s = handle.length / 2 + 0.03, handle.section / 2
    else:
        margin, half_s = max(0.025, handle.section / 2 + 0.012), handle.length / 2
    if style.face == "shaker" and handle.kind != "recessed":
        margin = max(margin, style.stile / 2)
    lo, hi = half_s + 0.04, leaf.height - half_s - 0.04
    s = float(np.clip(height_fraction * leaf.height, lo, max(lo, hi)))
    return leaf.width - margin, s


def drawer_box(frame: Frame, u, v, s, wall: float, bottom: float, rgba, *, inner_front: bool = True) -> list[Piece]:
    """An open drawer tray (two sides, back, bottom, optional inner front) filling local ranges u x v x s."""
    pieces = [
        frame.box(u, v, (s[0], s[0] + bottom), "tray_bottom", rgba),
        frame.box(u, (v[0], v[0] + wall), (s[0] + bottom, s[1]), "tray_side_a", rgba),
        frame.box(u, (v[1] - wall, v[1]), (s[0] + bottom, s[1]), "tray_side_b", rgba),
        frame.box((u[1] - wall, u[1]), (v[0] + wall, v[1] - wall), (s[0] + bottom, s[1]), "tray_back", rgba),
    ]
    if inner_front:
        pieces.append(frame.box((u[0], u[0] + wall), (v[0] + wall, v[1] - wall), (s[0] + bottom, s[1]), "tray_front",
                                rgba))
    return pieces


def drawer_pieces(frame: Frame, front_u, front_v, front_s, tray_u, tray_v, tray_s, style: PanelStyle,
                  handle: HandleStyle, rgba, tray_rgba, rng: np.random.Generator) -> list[Piece]:
    """Drawer front (face at front_u[0]) with a centred handle (two knobs on wide fronts), and its tray."""
    width = front_v[1] - front_v[0]
    height = front_s[1] - front_s[0]
    v_c = (front_v[0] + front_v[1]) / 2
    s_c = front_s[0] + height * (0.5 if height < 0.22 else float(rng.uniform(0.6, 0.8)))
    slot = None
    if handle.kind == "recessed":
        s_top = min(front_s[1] - 0.012, tray_s[1] - 0.028)
        s_c = s_top - handle.slot_height / 2
        length = min(handle.length, 0.6 * width)
        if s_top - handle.slot_height < front_s[0] + 0.01:  # front too low for a slot: a small pull instead
            handle = dataclasses.replace(handle, kind="pull", length=length, section=0.014, depth=0.012,
                                         clearance=0.028, post=0.01)
            s_c = (front_s[0] + front_s[1]) / 2
        else:
            slot = dataclasses.replace(slot_for(dataclasses.replace(handle, length=length), (v_c, s_c), along="v",
                                                hook="s"), pocket_kind="open")
    if style.face == "shaker" and handle.kind != "recessed":
        style = dataclasses.replace(style, face="flat")  # centred drawer handles sit on a flat face
    pieces = panel_pieces(frame, front_u, front_v, front_s, style, rgba, slot=slot)
    if handle.kind == "knob" and width > 0.55:
        for v in (front_v[0] + width / 4, front_v[1] - width / 4):
            pieces += handle_pieces(frame, handle, front_u[0], (v, s_c))
    elif handle.kind != "recessed":
        bar = dataclasses.replace(handle, length=min(handle.length, 0.7 * width))
        pieces += handle_pieces(frame, bar, front_u[0], (v_c, s_c), along="v")
    wall = float(rng.uniform(0.008, 0.014))
    pieces += drawer_box(frame, tray_u, tray_v, tray_s, wall, float(rng.uniform(0.004, 0.008)), tray_rgba,
                         inner_front=False)
    return pieces
