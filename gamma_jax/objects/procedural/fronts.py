"""Front-facing doors and drawers (opening toward -X) as ready `Part`s, shared by every category.

A front door is hinged on a vertical axis on its front plane at the hinge edge; a positive angle swings the free
edge toward -X. A drawer slides along -X. Callers give world rectangles (y and z ranges) and the front plane x.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gamma_jax.objects.procedural.builder import X, Y, Z, Frame, Part, front_frame, prismatic_part, revolute_part
from gamma_jax.objects.procedural.handles import HandleStyle
from gamma_jax.objects.procedural.parts import Leaf, PanelStyle, door_handle_position, drawer_pieces, leaf_pieces


def front_leaf(y_range, z_range, x_front: float, thickness: float, hinge_at_ymin: bool, gap: float,
               axis_ahead: float = 0.0) -> Leaf:
    """Layout of a front door over y_range x z_range whose front face is at x_front; the hinge axis lies on the
    hinge edge, `axis_ahead` metres in front of the face. Free-side obstacles must be at least `gap` away."""
    y0, y1 = y_range
    z0, z1 = z_range
    width = y1 - y0
    if hinge_at_ymin:
        frame = Frame((x_front - axis_ahead, y0, z0), tuple(X), tuple(Y), tuple(Z))
    else:
        frame = Frame((x_front - axis_ahead, y1, z0), tuple(X), tuple(-Y), tuple(Z))
    reach = math.hypot(axis_ahead, width) + gap / 2
    return Leaf(frame=frame, width=width, height=z1 - z0, thickness=thickness, u0=axis_ahead, reach=reach)


def max_swing_deg(leaf: Leaf, pieces) -> float:
    """Largest opening angle before a point of the leaf (a handle near the hinge, say) swings round past the hinge
    plane into the hinge-side wall: every point's polar angle about the axis (0 = into the object, 90 = toward
    the free edge) must stay below 270 deg."""
    local = np.concatenate([leaf.frame.local(p.world_vertices(np.eye(4))) for p in pieces])
    far = np.hypot(local[:, 0], local[:, 1]) > 0.002
    angles = np.degrees(np.arctan2(local[far, 1], local[far, 0]))
    return float(268.0 - angles.max())


def door_part(name: str, leaf: Leaf, style: PanelStyle, handle: HandleStyle | None, rgba, *, upper_deg: float,
              height_fraction: float = 0.5, along: str = "s", damping: float = 1.0, friction: float = 0.05,
              extra_pieces=(), label: str = "door", inside_pocket: bool = False) -> Part:
    """A hinged front door (panel, handle, `extra_pieces` in world coordinates) opening toward -X."""
    if handle is not None and handle.kind in ("bar", "pull"):
        room = leaf.height if along == "s" else leaf.width
        handle = dataclasses.replace(handle, length=min(handle.length, 0.7 * room - 0.02))
    elif handle is not None and handle.kind == "recessed":
        handle = dataclasses.replace(handle, length=min(handle.length, 0.6 * leaf.width - 0.04))
    handle_vs = door_handle_position(leaf, style, handle, height_fraction, along) if handle is not None else (0, 0)
    pieces = leaf_pieces(leaf, style, handle, handle_vs, rgba, along=along, inside_pocket=inside_pocket)
    pieces += list(extra_pieces)
    upper_deg = min(upper_deg, max_swing_deg(leaf, pieces))
    hinge = np.asarray(leaf.frame.origin, np.float64)
    return revolute_part(name, label, pieces, hinge, leaf.frame.s, -X, math.radians(upper_deg), damping=damping,
                         friction=friction)


def sample_door_dynamics(rng: np.random.Generator, heavy: bool = False) -> dict:
    """Furniture-like joint damping (N m s/rad) and dry friction (N m); safes are heavier."""
    if heavy:
        return {"damping": float(rng.uniform(3.0, 8.0)), "friction": float(rng.uniform(0.3, 1.0))}
    return {"damping": float(rng.uniform(0.5, 2.0)), "friction": float(rng.uniform(0.02, 0.2))}


def sample_drawer_dynamics(rng: np.random.Generator) -> dict:
    """Drawer slide damping (N s/m) and dry friction (N)."""
    return {"damping": float(rng.uniform(1.0, 3.0)), "friction": float(rng.uniform(0.05, 0.3))}


def drawer_part(name: str, rng: np.random.Generator, front_y, front_z, x_front: float, thickness: float,
                cavity_y, cavity_z, cavity_x_back: float, style: PanelStyle, handle: HandleStyle, rgba, tray_rgba,
                *, travel_fraction=(0.6, 0.9)) -> Part:
    """A drawer: front over front_y x front_z (face at x_front) and an open tray filling the cavity behind it
    (cavity_y x cavity_z, up to cavity_x_back) with side, top and back clearance; it slides out along -X by
    0.6-0.9 of the tray depth."""
    frame = front_frame()
    side = float(rng.uniform(0.006, 0.013))
    top = float(rng.uniform(0.012, 0.028))
    tray_u = (x_front + thickness, cavity_x_back - float(rng.uniform(0.01, 0.03)))
    tray_v = (cavity_y[0] + side, cavity_y[1] - side)
    tray_s = (cavity_z[0] + 0.003, cavity_z[1] - top)
    if tray_u[1] - tray_u[0] < 0.08 or tray_s[1] - tray_s[0] < 0.03:
        raise ValueError(f"drawer {name!r}: cavity too small for a tray ({tray_u}, {tray_s})")
    pieces = drawer_pieces(frame, (x_front, x_front + thickness), front_y, front_z, tray_u, tray_v, tray_s, style,
                           handle, rgba, tray_rgba, rng)
    origin = (x_front, (front_y[0] + front_y[1]) / 2, (front_z[0] + front_z[1]) / 2)
    travel = float(rng.uniform(*travel_fraction)) * (tray_u[1] - tray_u[0])
    return prismatic_part(name, "drawer", pieces, origin, -X, travel, **sample_drawer_dynamics(rng))
