"""Doors hinged on a horizontal axis: drop-down fronts (hinge at the bottom edge: oven doors, bureau and sideboard
fronts) and flip-up doors (hinge at the top edge: wall-cabinet flaps), opening toward -X.

A flap is a `Leaf` like a side-hinged door, laid out in a frame whose origin is on the hinge edge: u into the object,
v from the hinge toward the free edge (+Z for a drop-down front, -Z for a flip-up door), s along the horizontal hinge
axis (+Y). So the side-door machinery (reach-clipped panels, handle placement near the free edge, the swing limit)
applies unchanged; `fronts.door_part` turns it into a revolute part whose axis is +-Y, signed so that opening swings
the free edge out toward -X (a drop-down front rotates outward-down, a flip-up door outward-up). Both open at most
90 deg: past that a drop-down front would dip below its hinge (the plinth, the floor) and a flip-up door would swing
into a worktop's overhang. Handles run along the hinge (a horizontal bar near the free edge, or a knob centred on
it); recessed slots become small pulls, since a slot cut along the free edge would hook sideways.
"""

from __future__ import annotations

import dataclasses

from gamma_jax.objects.procedural.builder import X, Y, Z, Frame, Part
from gamma_jax.objects.procedural.fronts import door_part
from gamma_jax.objects.procedural.handles import HandleStyle
from gamma_jax.objects.procedural.parts import Leaf, PanelStyle

FLAP_HINGES = ("bottom", "top")
MAX_FLAP_DEG = 90.0


def flap_leaf(y_range, z_range, x_front: float, thickness: float, hinge: str, gap: float) -> Leaf:
    """Layout of a flap over y_range x z_range whose front face is at x_front, hinged along its `hinge` edge
    ("bottom": a drop-down front, "top": a flip-up door) on the front plane."""
    if hinge not in FLAP_HINGES:
        raise ValueError(f"flap hinge must be one of {FLAP_HINGES}, got {hinge!r}")
    y0, y1 = y_range
    z0, z1 = z_range
    if hinge == "bottom":
        frame = Frame((x_front, y0, z0), tuple(X), tuple(Z), tuple(Y))
    else:
        frame = Frame((x_front, y0, z1), tuple(X), tuple(-Z), tuple(Y))
    height = z1 - z0
    return Leaf(frame=frame, width=height, height=y1 - y0, thickness=thickness, u0=0.0, reach=height + gap / 2)


def flap_handle(handle: HandleStyle | None, leaf: Leaf) -> HandleStyle | None:
    """The handle a flap gets: bars and pulls as they are (at most 70 % of the hinge length), knobs as they are,
    a recessed slot as a small pull of the slot's length."""
    if handle is None or handle.kind != "recessed":
        return handle
    return dataclasses.replace(handle, kind="pull", length=min(max(handle.length, 0.08), 0.6 * leaf.height),
                               section=0.014, depth=0.012, clearance=0.03, post=0.01)


def flap_part(name: str, leaf: Leaf, style: PanelStyle, handle: HandleStyle | None, rgba, *, upper_deg: float,
              damping: float = 1.0, friction: float = 0.05, extra_pieces=(), label: str = "door") -> Part:
    """A horizontally hinged door (panel, handle along the hinge centred just inside the free edge, `extra_pieces`
    in world coordinates) opening toward -X by at most MAX_FLAP_DEG."""
    return door_part(name, leaf, style, flap_handle(handle, leaf), rgba, upper_deg=min(upper_deg, MAX_FLAP_DEG),
                     height_fraction=0.5, along="s", damping=damping, friction=friction, extra_pieces=extra_pieces,
                     label=label)
