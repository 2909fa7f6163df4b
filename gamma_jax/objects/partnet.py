"""Read a PartNet-Mobility object folder (mobility.urdf, semantics.txt, meta.json, textured_objs/) into an
ArticulatedObject in the world convention: Z up, front facing -X, centred on x = y = 0, bottom on the floor z = 0.

Rules, in the order they are applied:
- Frames: every URDF link's world pose is found by walking the tree from the root (child = parent @ joint origin,
  all joints at 0), so the root fixed joint's rpy (1.5708 0 -1.5708 in PartNet files: Y-up -> Z-up, front -> -X)
  is honoured, not assumed. A stray link (no joint, no geometry) is dropped; any other second root is an error.
- Geometry: a link's <visual> and <collision> pieces are de-duplicated (same resolved file or primitive, same
  scale, same origin); when the two lists share pieces (PartNet: they are copies) their union is used, so a piece
  missing from one list is kept; when they share nothing the visuals are used (what a camera sees). Mesh files
  must lie inside the folder (see urdf.resolve_mesh_file for the names accepted). A missing mesh file or an empty
  mesh is skipped with a note, as SAPIEN does (PartNet-Mobility URDFs name OBJ files that never existed).
- Fixed joints: a link on a fixed joint is merged into its parent (pieces re-expressed in the parent's frame; their
  names are prefixed with the merged link's semantic label, e.g. "handle/handle-3"); the parent keeps its label.
  The URDF root and everything fixed to it become the root link, named and labelled after the root's first fixed
  child when the root itself is empty and unlabelled (PartNet's "base"), so 46236's root is "link_2".
- Links without geometry (after merging): a door/drawer/lid-labelled one is an error; one with nothing movable
  below it is dropped with its joint; one between two joints is kept without pieces, labelled "helper" when
  semantics.txt does not list it. PartNet's screw-like parts (semantics "slider"/"slider+", mobility_v2
  "rotates") are such chains: body -prismatic-> link_k_helper -continuous-> link_k. ArticulatedObject.movable_parts
  then picks the joint whose child is the labelled part (the rotation); the helper's slide stays in `joints`.
- Joints: revolute, prismatic, continuous (-> revolute, unlimited); floating/planar are refused; limits, axes and
  their repairs as in urdf.py. Axes are given in the world frame at rest, origins are the child frame's world
  position. Orientation: the closed state is the limit nearest 0 (value 0 is the meshes' rest pose); when that is
  the upper limit (e.g. [-1.57, 0]) the axis and range are negated ([0, 1.57]), so opening always increases the
  value. A range that still excludes 0 (e.g. [0.2, 1.0]) is kept; the MJCF converter starts the joint at its
  lower limit (Joint.start_value). <dynamics> damping/friction are used when given; <mimic> is ignored.
- Labels come from semantics.txt ("link_name joint_kind label"; names with spaces are matched against the URDF's
  link names); a link it does not list takes its label from mobility_v2.json, else "body"; without semantics.txt
  every label comes from mobility_v2.json. Link and joint names with whitespace get '_' instead (noted).
- semantics.txt naming links the URDF lacks: a MissingSemanticLinksWarning (folder, file, names), and every link
  neither label file labels becomes a "door" / "drawer" when a revolute / prismatic joint with a real range moves
  it and it is large (partnet_fallback.py states the thresholds), so the object keeps its movable parts.
- Scale: native by default; `scale` multiplies, `target_diagonal` sets the bounding-box diagonal. Finally the
  object is put on the floor (ArticulatedObject.on_floor).
Non-fatal repairs are collected as notes (load_partnet_with_notes); anything unreadable raises ObjectFormatError.
Labels and metadata files are read in partnet_meta.py, link geometry in partnet_geometry.py.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

import numpy as np

from gamma_jax.objects.partnet_fallback import joint_parts, warn_missing_links
from gamma_jax.objects.partnet_geometry import link_pieces
from gamma_jax.objects.partnet_meta import SEMANTIC_KINDS, cross_check_mobility, read_labels, read_meta, read_mobility
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, movable_label_family
from gamma_jax.objects.urdf import ObjectFormatError, UrdfJoint, UrdfModel, kinematic_tree, parse_urdf
from gamma_jax.types import JointType

__all__ = ["ObjectFormatError", "load_partnet", "load_partnet_with_notes"]

HELPER_LABEL = "helper"


def load_partnet(folder: str | os.PathLike, *, scale: float | None = None,
                 target_diagonal: float | None = None) -> ArticulatedObject:
    """Load a PartNet-Mobility folder as an ArticulatedObject on the floor (see the module docstring)."""
    return load_partnet_with_notes(folder, scale=scale, target_diagonal=target_diagonal)[0]


def load_partnet_with_notes(folder: str | os.PathLike, *, scale: float | None = None,
                            target_diagonal: float | None = None) -> tuple[ArticulatedObject, tuple[str, ...]]:
    """Like load_partnet, also returning the notes on every non-fatal repair (normalised axes, skipped pieces, ...)."""
    if scale is not None and target_diagonal is not None:
        raise ValueError("pass either scale or target_diagonal, not both")
    if target_diagonal is not None and not (math.isfinite(target_diagonal) and target_diagonal > 0):
        raise ValueError(f"target_diagonal must be a positive finite number, got {target_diagonal!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise ObjectFormatError(f"{folder}: not a folder")
    model = parse_urdf(folder / "mobility.urdf")
    notes = list(model.notes)
    entries = read_mobility(folder / "mobility_v2.json", notes)
    labels = read_labels(folder, [link.name for link in model.links], entries, notes)
    name, category = read_meta(folder, notes)
    root, parent_joint, order = kinematic_tree(model, notes)
    world = _world_poses(root, parent_joint, order)
    local_pieces, problems = link_pieces(folder, model, order, notes)
    head = _group_heads(model, root, parent_joint, order, labels)
    links, joints, raw_axes = _assemble(model, order, head, world, local_pieces, problems, labels, notes)
    cross_check_mobility(folder / "mobility_v2.json", entries, raw_axes, world, world[head[root]], notes)

    obj = ArticulatedObject(name, category, tuple(links), tuple(joints), source=str(folder))
    if not any(link.pieces for link in obj.links):
        raise ObjectFormatError(f"{model.path}: no link has any geometry")
    urdf_links = {link.name for link in model.links}
    missing = [link for link in labels if link not in urdf_links]
    if missing:
        warn_missing_links(folder, missing)
        obj = joint_parts(obj, {link.name for link in obj.links if link.name not in labels}, notes)
    if scale is not None:
        obj = obj.transformed(np.eye(4), scale)
    elif target_diagonal is not None:
        if not obj.diagonal() > 0:
            raise ObjectFormatError(f"{model.path}: all geometry is a single point, cannot rescale")
        obj = obj.transformed(np.eye(4), target_diagonal / obj.diagonal())
    return _public_names(obj, notes).on_floor(), tuple(notes)


# --- frames -------------------------------------------------------------------------------------------------


def _world_poses(root: str, parent_joint: dict[str, UrdfJoint], order: list[str]) -> dict[str, np.ndarray]:
    world = {root: np.eye(4)}
    for name in order[1:]:
        joint = parent_joint[name]
        world[name] = world[joint.parent] @ joint.origin
    return world


def _group_heads(model: UrdfModel, root: str, parent_joint: dict[str, UrdfJoint], order: list[str],
                 labels: dict) -> dict[str, str]:
    """Each link -> the link it is merged into (itself unless its parent joint is fixed)."""
    head: dict[str, str] = {}
    for name in order:
        joint = parent_joint.get(name)
        head[name] = name if joint is None or joint.type != "fixed" else head[joint.parent]
    root_link = model.link(root)
    root_head = root
    if not (root_link.visuals or root_link.collisions) and root not in labels:
        fixed = [j.child for j in model.joints if j.parent == root and j.type == "fixed"]
        root_head = fixed[0] if fixed else root
    return {name: (root_head if h == root else h) for name, h in head.items()}


# --- assembly -------------------------------------------------------------------------------------------------


def _assemble(model: UrdfModel, order: list[str], head: dict[str, str], world: dict[str, np.ndarray],
              local_pieces: dict[str, list[Piece]], problems: dict[str, list[str]], labels: dict,
              notes: list[str]) -> tuple[list[Link], list[Joint], dict[str, np.ndarray]]:
    """Links (one per kept group head, root first) with their members' pieces, the movable joints, raw world axes."""
    root_head = head[order[0]]
    parent_joint = {j.child: j for j in model.joints}
    heads = [root_head] + [n for n in order if head[n] == n != root_head]
    pieces = {h: [] for h in heads}
    labels = dict(labels)
    for member in order:
        link_name = head[member]
        relative = np.linalg.inv(world[link_name]) @ world[member]
        prefix = "" if member == link_name else labels.get(member, ("", member))[1] + "/"
        pieces[link_name] += [dataclasses.replace(p, pose=relative @ p.pose, name=prefix + p.name)
                              for p in local_pieces[member]]
        if member != link_name and movable_label_family(labels.get(member, ("", ""))[1]):
            inherit = link_name not in labels and link_name != root_head
            if inherit:
                labels[link_name] = labels[member]
            notes.append(f"{model.path}: link {member!r} (labelled {labels[member][1]!r}) is fixed to "
                         f"{link_name!r} and merged into it" + (", which takes its label" if inherit else ""))
    kept, label_of = _keep_links(model, heads, head, pieces, problems, labels, parent_joint, notes)
    links, joints, raw_axes = [], [], {}
    for link_name in kept:
        links.append(Link(link_name, world[link_name], tuple(pieces[link_name]), label_of[link_name]))
        urdf_joint = parent_joint.get(link_name)
        if urdf_joint is not None and link_name != root_head:
            joint, raw_axes[link_name] = _world_joint(urdf_joint, head[urdf_joint.parent], world[link_name],
                                                      f"{model.path}: joint {urdf_joint.name!r}", notes)
            joints.append(joint)
        _check_semantic_kind(model, link_name, urdf_joint, labels, link_name == root_head, label_of, notes)
    return links, joints, raw_axes


def _keep_links(model: UrdfModel, heads: list[str], head: dict[str, str], pieces: dict[str, list[Piece]],
                problems: dict[str, list[str]], labels: dict, parent_joint: dict[str, UrdfJoint],
                notes: list[str]) -> tuple[list[str], dict[str, str]]:
    """The group heads to keep (geometry-less leaves dropped, children first) and each one's label."""
    parent_of = {h: head[parent_joint[h].parent] for h in heads[1:]}
    dropped: set[str] = set()
    for name in reversed(heads[1:]):
        if pieces[name]:
            continue
        label = labels.get(name, ("", ""))[1]
        if movable_label_family(label):
            reasons = [p for member, h in head.items() if h == name for p in problems.get(member, ())]
            start = f"{reasons[0]}, and link" if reasons else f"{model.path}: link"
            raise ObjectFormatError(f"{start} {name!r} (labelled {label!r}, a part GAMMA evaluates) has no "
                                    f"{'other ' if reasons else ''}geometry")
        if not any(parent_of.get(c) == name for c in heads if c not in dropped):
            dropped.add(name)
            notes.append(f"{model.path}: link {name!r} has no geometry and nothing movable below it: dropped with "
                         f"its joint {parent_joint[name].name!r}")
    kept = [h for h in heads if h not in dropped]
    label_of = {}
    for name in kept:
        label = labels.get(name, ("", ""))[1]
        if not label and not pieces[name] and name != heads[0]:
            below = [parent_joint[c].name for c in kept if parent_of.get(c) == name]
            label = HELPER_LABEL
            notes.append(f"{model.path}: link {name!r} has no geometry and is not in semantics.txt: a helper link "
                         f"between joint {parent_joint[name].name!r} ({parent_joint[name].type}) and {below}, "
                         f"labelled {HELPER_LABEL!r}")
        elif not label:
            label = "body"
            notes.append(f"{Path(model.path).parent / 'semantics.txt'}: link {name!r} not listed, labelled 'body'")
        label_of[name] = label
    return kept, label_of


def _world_joint(urdf_joint: UrdfJoint, parent: str, child_pose: np.ndarray, where: str,
                 notes: list[str]) -> tuple[Joint, np.ndarray]:
    """The joint in the world frame at rest, oriented so that opening increases the value; also the raw axis."""
    axis = child_pose[:3, :3] @ urdf_joint.axis
    raw_axis = axis.copy()
    kind = JointType.parse(urdf_joint.type)  # URDF revolute / continuous / prismatic
    lower, upper = urdf_joint.lower, urdf_joint.upper
    if lower is not None and upper is not None:
        if abs(upper) < abs(lower):
            axis, lower, upper = -axis, -upper, -lower
            notes.append(f"{where}: opens toward negative values, axis and range flipped to [{lower:.6g}, {upper:.6g}]")
        if lower < 0 < upper:
            notes.append(f"{where}: range [{lower:.6g}, {upper:.6g}] straddles the rest pose 0")
        elif lower > 0:
            notes.append(f"{where}: range [{lower:.6g}, {upper:.6g}] excludes the rest pose 0 (the meshes' pose); "
                         f"the closed state is {lower:.6g}")
    extra = {k: v for k, v in (("damping", urdf_joint.damping), ("friction", urdf_joint.friction)) if v is not None}
    joint = Joint(urdf_joint.name, kind, parent, urdf_joint.child, axis, child_pose[:3, 3].copy(), lower, upper,
                  **extra)
    return joint, raw_axis


def _check_semantic_kind(model: UrdfModel, link: str, joint: UrdfJoint | None, labels: dict, is_root: bool,
                         label_of: dict[str, str], notes: list[str]) -> None:
    """Note a semantics.txt joint kind that disagrees with the URDF (a helper's joint counts for its child)."""
    kind = labels.get(link, ("", ""))[0]
    expected = SEMANTIC_KINDS.get(kind)
    actual = {"fixed"} if (joint is None or is_root) else {joint.type}
    if joint is not None and label_of.get(joint.parent) == HELPER_LABEL:
        helper_joint = next((j for j in model.joints if j.child == joint.parent), None)
        actual |= {helper_joint.type} if helper_joint is not None else set()
    if (expected is not None and not actual & set(expected)) or (expected is None and kind and actual != {"fixed"}):
        notes.append(f"{Path(model.path).parent / 'semantics.txt'}: link {link!r} marked {kind!r} but its joint is "
                     f"{'/'.join(sorted(actual))}")


def _public_names(obj: ArticulatedObject, notes: list[str]) -> ArticulatedObject:
    """Whitespace in link and joint names becomes '_' (later stages write names into space-separated lists)."""
    taken = {link.name for link in obj.links} | {joint.name for joint in obj.joints}
    renamed: dict[str, str] = {}
    for original in [link.name for link in obj.links] + [joint.name for joint in obj.joints]:
        if re.search(r"\s", original) and original not in renamed:
            base = candidate = re.sub(r"\s+", "_", original.strip()) or "link"
            k = 0
            while candidate in taken:
                k += 1
                candidate = f"{base}_{k}"
            taken.add(candidate)
            renamed[original] = candidate
            notes.append(f"{obj.source}: name {original!r} written as {candidate!r}")
    if not renamed:
        return obj
    name = lambda n: renamed.get(n, n)  # noqa: E731
    links = tuple(dataclasses.replace(link, name=name(link.name)) for link in obj.links)
    joints = tuple(dataclasses.replace(j, name=name(j.name), parent=name(j.parent), child=name(j.child))
                   for j in obj.joints)
    return dataclasses.replace(obj, links=links, joints=joints)
