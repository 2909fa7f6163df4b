"""When semantics.txt names links that mobility.urdf does not have, recover the movable parts from the joints.

Real folders arrive with label files that do not match their URDF (a refrigerator whose door link is called
`door_frame` in one file and `link_0` in the other). The loader then has no label for the real links, calls them
"body", and the object silently loses every movable part. Instead, load_partnet warns (a UserWarning naming the
folder, the semantics file and the missing link names, see `warn_missing_links`) and relabels by `joint_parts`:

A link the label files leave unlabelled becomes a part when its own joint (the one whose child it is)
- is revolute with a limited range of at least MIN_TURN_RANGE (10 deg), or prismatic with a limited range of at
  least MIN_SLIDE_FRACTION (2 %) of the object's bounding-box diagonal ("a real range": doors open 60 deg and more,
  drawers slide 20 % of the diagonal and more, while toggles and switch rockers move a few degrees or millimetres;
  `continuous` joints count as no range, because on furniture they are knobs, wheels and turntables), and
- moves a large link: the bounding-box diagonal of the link's own geometry (fixed children merged in) is at least
  MIN_LINK_FRACTION (15 %) of the object's diagonal (a door or drawer front of a five-drawer cabinet is 40 % or
  more; knobs, buttons and casters are 2-8 %).
A revolute part is labelled "door", a prismatic one "drawer" (the two families GAMMA evaluates by joint type; a lid
counts as a door-like revolute part). Both fractions are relative, so the rule is the same at PartNet's native
scale (diagonal about 2) and in metres. Links that semantics.txt or mobility_v2.json do label keep their label.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np

from gamma_jax.objects.types import ArticulatedObject, Joint, Link, movable_label_family
from gamma_jax.types import JointType

__all__ = ["MIN_LINK_FRACTION", "MIN_SLIDE_FRACTION", "MIN_TURN_RANGE", "MissingSemanticLinksWarning",
           "is_joint_part", "joint_parts", "warn_missing_links"]

MIN_TURN_RANGE = math.radians(10.0)
MIN_SLIDE_FRACTION = 0.02
MIN_LINK_FRACTION = 0.15
FALLBACK_LABELS = {JointType.REVOLUTE: "door", JointType.PRISMATIC: "drawer"}


class MissingSemanticLinksWarning(UserWarning):
    """semantics.txt names links that mobility.urdf does not have; movable parts were taken from the joints."""


def warn_missing_links(folder: Path, missing: list[str]) -> None:
    """Warn (MissingSemanticLinksWarning) that `folder`/semantics.txt names links absent from its URDF."""
    warnings.warn(f"{folder}: {folder / 'semantics.txt'} names links that mobility.urdf does not have: "
                  f"{', '.join(repr(m) for m in missing)}; movable parts are taken from the joints instead "
                  f"(gamma_jax.objects.partnet_fallback)", MissingSemanticLinksWarning, stacklevel=3)


def link_extent(link: Link) -> float:
    """Bounding-box diagonal of the link's own pieces at rest (0 without geometry)."""
    if not link.pieces:
        return 0.0
    points = np.concatenate([p.world_vertices(link.pose) for p in link.pieces], axis=0)
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def is_joint_part(joint: Joint, link: Link, diagonal: float) -> bool:
    """The fallback rule (module docstring): a real limited range moving a large link."""
    if not joint.limited or not diagonal > 0:
        return False
    travel = joint.upper - joint.lower
    if joint.type == JointType.REVOLUTE:
        real_range = travel >= MIN_TURN_RANGE
    elif joint.type == JointType.PRISMATIC:
        real_range = travel >= MIN_SLIDE_FRACTION * diagonal
    else:
        return False
    return bool(real_range and link_extent(link) >= MIN_LINK_FRACTION * diagonal)


def joint_parts(obj: ArticulatedObject, unlabelled: set[str], notes: list[str]) -> ArticulatedObject:
    """`obj` with each unlabelled link that passes is_joint_part relabelled "door" / "drawer" (noted)."""
    diagonal = obj.diagonal()
    links = []
    for link in obj.links:
        joint = obj.joint_of(link.name)
        if (link.name in unlabelled and joint is not None and movable_label_family(link.label) is None
                and is_joint_part(joint, link, diagonal)):
            label = FALLBACK_LABELS[joint.type]
            notes.append(f"{obj.source}: link {link.name!r} (unlabelled) moved by {joint.type.label} joint "
                         f"{joint.name!r} over [{joint.lower:.4g}, {joint.upper:.4g}] with {link_extent(link):.3g} of "
                         f"{diagonal:.3g} diagonal: taken as a {label!r} part")
            link = dataclasses.replace(link, label=label)
        links.append(link)
    return dataclasses.replace(obj, links=tuple(links))
