"""Handles sized for a parallel gripper of 8 cm opening: bars, U pulls, knobs, levers, T handles, recessed slots.

Handles are pieces of the moving link, built in that part's `Frame` with the panel's front face at u = `u_face`
(u grows into the object, so the handle stands at u < u_face). Graspable sections are 10-35 mm thick and stand
25-45 mm off the panel on posts; knobs are 25-40 mm across. Piece names say what a piece is for: `grip_*` is what
the gripper closes on, `post*`/`stem` carry it, `pocket_*` lines a recessed pull.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gamma_jax.objects.procedural.builder import METAL, Frame, regular_polygon
from gamma_jax.objects.types import Piece

AXES = {"u": 0, "v": 1, "s": 2}
HANDLE_KINDS = ("bar", "pull", "knob", "recessed")


@dataclasses.dataclass(frozen=True)
class HandleStyle:
    """One handle's shape. `length` is the bar or slot length; `section`/`depth` the grip's cross-section across
    and along the panel normal; `clearance` the gap between the grip and the panel (or the knob stem's length)."""

    kind: str
    length: float = 0.0
    section: float = 0.02
    depth: float = 0.015
    clearance: float = 0.035
    post: float = 0.012
    inset: float = 0.0
    round_sides: int = 0  # 0: square bar, else a polygonal (round) bar
    diameter: float = 0.03
    head: float = 0.015
    slot_height: float = 0.03
    pocket: float = 0.03
    rgba: tuple = METAL


def sample_handle(rng: np.random.Generator, kinds=HANDLE_KINDS, weights=None, length=(0.08, 0.3),
                  rgba=METAL) -> HandleStyle:
    """A random handle of one of `kinds` (probabilities `weights`), bar length drawn from `length`."""
    kind = str(rng.choice(list(kinds), p=None if weights is None else np.asarray(weights) / np.sum(weights)))
    if kind in ("bar", "pull"):
        section = float(rng.uniform(0.012, 0.03))
        return HandleStyle(kind=kind, length=float(rng.uniform(*length)), section=section,
                           depth=float(rng.uniform(0.01, min(0.025, section + 0.005))),
                           clearance=float(rng.uniform(0.027, 0.043)), post=float(rng.uniform(0.008, 0.016)),
                           inset=0.0 if kind == "pull" else float(rng.uniform(0.08, 0.2)),
                           round_sides=int(rng.choice([0, 0, 8, 12])), rgba=rgba)
    if kind == "knob":
        return HandleStyle(kind=kind, diameter=float(rng.uniform(0.027, 0.039)), head=float(rng.uniform(0.012, 0.02)),
                           clearance=float(rng.uniform(0.018, 0.028)), round_sides=int(rng.choice([12, 16, 24])),
                           rgba=rgba)
    if kind == "recessed":
        return HandleStyle(kind=kind, length=float(rng.uniform(max(0.08, length[0]), max(0.1, min(0.2, length[1])))),
                           slot_height=float(rng.uniform(0.024, 0.034)), pocket=float(rng.uniform(0.027, 0.04)),
                           rgba=rgba)
    raise ValueError(f"unknown handle kind {kind!r}; expected one of {HANDLE_KINDS}")


def rod(frame: Frame, centre, axis: str, length: float, radius: float, sides: int, name: str, rgba,
        chamfer: float = 0.0) -> Piece:
    """A convex polygonal rod (a cylinder stand-in the ray caster sees) along local `axis` through `centre`."""
    k = AXES[axis]
    others = [i for i in range(3) if i != k]
    centre = np.asarray(centre, np.float64)
    pts = []
    levels = [(-length / 2, radius), (length / 2, radius)]
    if chamfer > 0:
        c = min(chamfer, 0.45 * length, 0.6 * radius)
        levels = [(-length / 2, radius - c), (-length / 2 + c, radius), (length / 2, radius)]
    for offset, r in levels:
        for a, b in regular_polygon(r, sides, phase=np.pi / sides):
            p = centre.copy()
            p[k] += offset
            p[others[0]] += a
            p[others[1]] += b
            pts.append(p)
    return frame.hull(pts, name, rgba)


def _span_box(frame: Frame, u, along: str, long_range, across_centre, across_size, name, rgba) -> Piece:
    ranges = {"u": tuple(u)}
    across = "s" if along == "v" else "v"
    ranges[along] = tuple(long_range)
    ranges[across] = (across_centre - across_size / 2, across_centre + across_size / 2)
    return frame.box(ranges["u"], ranges["v"], ranges["s"], name, rgba)


def bar_pieces(frame: Frame, style: HandleStyle, u_face: float, centre_vs, along: str) -> list[Piece]:
    """A bar or U pull whose grip runs along local `along` ('v' or 's'), centred at (v, s) = `centre_vs`."""
    c = {"v": float(centre_vs[0]), "s": float(centre_vs[1])}
    across = "s" if along == "v" else "v"
    grip_u = (u_face - style.clearance - style.depth, u_face - style.clearance)
    half = style.length / 2
    pieces = []
    if style.round_sides:
        radius = min(style.section, style.depth) / 2 + 0.002
        mid = [0.0, 0.0, 0.0]
        mid[0] = u_face - style.clearance - radius
        mid[AXES[along]] = c[along]
        mid[AXES[across]] = c[across]
        pieces.append(rod(frame, mid, along, style.length, radius, style.round_sides, "grip_bar", style.rgba))
        grip_u = (u_face - style.clearance - 2 * radius, u_face - style.clearance)
    else:
        pieces.append(_span_box(frame, grip_u, along, (c[along] - half, c[along] + half), c[across], style.section,
                                "grip_bar", style.rgba))
    post_offset = half - style.inset * style.length - style.post / 2
    post_across = min(style.section, style.post + 0.004)
    for sign in (-1.0, 1.0):
        centre = c[along] + sign * post_offset
        pieces.append(_span_box(frame, (grip_u[1] - 0.002, u_face), along,
                                (centre - style.post / 2, centre + style.post / 2), c[across], post_across,
                                f"post_{'ab'[sign > 0]}", style.rgba))
    return pieces


def knob_pieces(frame: Frame, style: HandleStyle, u_face: float, centre_vs) -> list[Piece]:
    """A round knob: a thin stem standing `clearance` off the panel and a head of `diameter`."""
    v, s = float(centre_vs[0]), float(centre_vs[1])
    head_u = u_face - style.clearance - style.head / 2
    stem_r = min(0.008, style.diameter * 0.3)
    stem = rod(frame, (u_face - style.clearance / 2 - 0.001, v, s), "u", style.clearance + 0.002, stem_r,
               style.round_sides, "knob_stem", style.rgba)
    head = rod(frame, (head_u, v, s), "u", style.head, style.diameter / 2, style.round_sides, "grip_knob", style.rgba,
               chamfer=0.003)
    return [stem, head]


def handle_pieces(frame: Frame, style: HandleStyle, u_face: float, centre_vs, along: str = "s") -> list[Piece]:
    """Pieces of a bar/pull/knob handle (recessed pulls are cut into the panel: see parts.panel_pieces)."""
    if style.kind in ("bar", "pull"):
        return bar_pieces(frame, style, u_face, centre_vs, along)
    if style.kind == "knob":
        return knob_pieces(frame, style, u_face, centre_vs)
    if style.kind == "recessed":
        return []
    raise ValueError(f"unknown handle kind {style.kind!r}; expected one of {HANDLE_KINDS}")


def lever_pieces(frame: Frame, rng: np.random.Generator, u_face: float, centre_vs, toward_v: float,
                 rgba=METAL, backplate: bool = True, max_arm: float = 0.14) -> list[Piece]:
    """A door lever: backplate (optional), a round rose/post standing off, and a grip arm pointing along
    `toward_v` (+1/-1 in v, i.e. away from the door's free edge)."""
    v, s = float(centre_vs[0]), float(centre_vs[1])
    pieces = []
    face = u_face
    if backplate:
        plate_t = float(rng.uniform(0.004, 0.009))
        plate_w, plate_h = float(rng.uniform(0.04, 0.06)), float(rng.uniform(0.16, 0.26))
        pieces.append(frame.box((face - plate_t, face), (v - plate_w / 2, v + plate_w / 2),
                                (s - plate_h * 0.35, s + plate_h * 0.65), "backplate", rgba))
        face -= plate_t
    standoff = float(rng.uniform(0.028, 0.042))
    arm_t = float(rng.uniform(0.014, 0.022))
    arm_h = float(rng.uniform(0.014, 0.024))
    arm_len = min(float(rng.uniform(0.1, 0.14)), max_arm)
    rose_r = float(rng.uniform(0.009, 0.013))
    pieces.append(rod(frame, (face - standoff / 2 - arm_t / 2, v, s), "u", standoff + arm_t, rose_r, 12, "post_rose",
                      rgba))
    arm_v = sorted((v - toward_v * rose_r, v + toward_v * arm_len))
    pieces.append(frame.box((face - standoff - arm_t, face - standoff), arm_v, (s - arm_h / 2, s + arm_h / 2),
                            "grip_lever", rgba))
    return pieces


def t_handle_pieces(frame: Frame, rng: np.random.Generator, u_face: float, centre_vs, rgba=METAL, *,
                    horizontal: bool = True, max_length: float = 0.17) -> list[Piece]:
    """A safe's T handle: a hub and post off the door and a cross bar (the grip, along v when `horizontal`, at most
    `max_length` long) at its end."""
    v, s = float(centre_vs[0]), float(centre_vs[1])
    standoff = float(rng.uniform(0.03, 0.042))
    bar_t = float(rng.uniform(0.016, 0.026))
    bar_len = min(float(rng.uniform(0.1, 0.17)), max_length)
    hub_r = float(rng.uniform(0.025, 0.035))
    hub_t = float(rng.uniform(0.006, 0.012))
    pieces = [rod(frame, (u_face - hub_t / 2, v, s), "u", hub_t, hub_r, 16, "hub", rgba),
              rod(frame, (u_face - hub_t - standoff / 2 - bar_t / 2, v, s), "u", standoff + bar_t, 0.009, 12,
                  "post_t", rgba)]
    along = "v" if horizontal else "s"
    pieces.append(_span_box(frame, (u_face - hub_t - standoff - bar_t, u_face - hub_t - standoff), along,
                            ((v if horizontal else s) - bar_len / 2, (v if horizontal else s) + bar_len / 2),
                            s if horizontal else v, bar_t, "grip_t", rgba))
    return pieces
