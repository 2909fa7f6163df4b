"""PartNet-Mobility's side files: semantic labels (semantics.txt, completed by mobility_v2.json), the name and
category (meta.json), and a cross-check of mobility_v2.json's joint axes against mobility.urdf's.

Labels are (joint_kind, label) per URDF link. Problems that leave the object usable become notes; a missing
semantics.txt without mobility_v2.json labels, or an unreadable meta.json, raises ObjectFormatError.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from gamma_jax.objects.types import canonical_category, movable_label_family
from gamma_jax.objects.urdf import ObjectFormatError

SEMANTIC_KINDS = {"hinge": ("revolute", "continuous"), "slider": ("prismatic",),
                  "slider+": ("prismatic", "revolute", "continuous")}


def read_mobility(path: Path, notes: list[str]) -> list[dict]:
    """mobility_v2.json entries (a list of dicts), [] when absent or unreadable (noted)."""
    if not path.exists():
        return []
    try:
        entries = json.loads(path.read_text(encoding="utf-8-sig", errors="replace"))
    except (OSError, ValueError) as exc:
        notes.append(f"{path}: not read ({type(exc).__name__}: {exc})")
        return []
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        notes.append(f"{path}: not a list of link entries, not used")
        return []
    return entries


def _mobility_labels(entries: list[dict]) -> dict[str, tuple[str, str]]:
    """{link_name: (joint_kind, label)} from mobility_v2.json (link name 'link_<id>' unless given)."""
    labels = {}
    for entry in entries:
        link = entry.get("link_name") or (f"link_{entry['id']}" if "id" in entry else "")
        label = str(entry.get("name") or "").strip().replace(" ", "_")
        if link and label:
            labels[str(link)] = (str(entry.get("joint") or ""), label)
    return labels


def read_labels(folder: Path, link_names: list[str], entries: list[dict],
                notes: list[str]) -> dict[str, tuple[str, str]]:
    """{link: (joint_kind, label)}: semantics.txt, completed (or, when it is missing, replaced) by mobility_v2.json."""
    path = folder / "semantics.txt"
    fallback = _mobility_labels(entries)
    if not path.exists():
        if not fallback:
            raise ObjectFormatError(f"{path}: file not found (and no mobility_v2.json labels to use instead)")
        notes.append(f"{path}: file not found, labels taken from mobility_v2.json")
        return {link: value for link, value in fallback.items() if link in link_names}
    labels = _read_semantics(path, link_names, notes)
    for link, (_, label) in labels.items():
        other = fallback.get(link, ("", label))[1]
        if movable_label_family(other) != movable_label_family(label):
            notes.append(f"{path}: link {link!r} is {label!r} but mobility_v2.json calls it {other!r}; "
                         f"{label!r} kept")
    for link in link_names:
        if link not in labels and link in fallback:
            labels[link] = fallback[link]
            notes.append(f"{path}: link {link!r} not listed, label {fallback[link][1]!r} from mobility_v2.json")
    return labels


def _read_semantics(path: Path, link_names: list[str], notes: list[str]) -> dict[str, tuple[str, str]]:
    """semantics.txt -> {link_name: (joint_kind, label)}; a label with spaces is joined with '_'."""
    try:
        text = path.read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise ObjectFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    spaced = sorted((n for n in link_names if re.search(r"\s", n)), key=len, reverse=True)
    entries: dict[str, tuple[str, str]] = {}
    for line_no, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        name = next((n for n in spaced if re.match(re.escape(n) + r"\s", stripped)), None)
        parts = [name] + stripped[len(name):].split() if name else stripped.split()
        if len(parts) < 3:
            notes.append(f"{path}: line {line_no}: expected 'link_name joint_kind label', got {line!r}, ignored")
            continue
        if parts[0] in entries:
            notes.append(f"{path}: line {line_no}: link {parts[0]!r} listed again, first entry kept")
            continue
        entries[parts[0]] = (parts[1], "_".join(parts[2:]))
    for listed in entries:
        if listed not in link_names:
            notes.append(f"{path}: link {listed!r} is not in mobility.urdf, ignored")
    return entries


def read_meta(folder: Path, notes: list[str]) -> tuple[str, str]:
    """(name, category) from meta.json: anno_id, else model_id, else the folder name; model_cat as our category
    name (canonical_category), 'unknown' when missing."""
    path = folder / "meta.json"
    if not path.exists():
        notes.append(f"{path}: not found, name from the folder, category 'unknown'")
        return folder.name, "unknown"
    try:
        meta = json.loads(path.read_text(encoding="utf-8-sig", errors="replace"))
    except json.JSONDecodeError as exc:
        raise ObjectFormatError(f"{path}: malformed JSON at line {exc.lineno}: {exc.msg}") from None
    if not isinstance(meta, dict):
        raise ObjectFormatError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    name = str(meta.get("anno_id") or meta.get("model_id") or folder.name)
    model_cat = meta.get("model_cat")
    if not isinstance(model_cat, str) or not model_cat.strip():
        notes.append(f"{path}: no model_cat, category 'unknown'")
        return name, "unknown"
    return name, canonical_category(model_cat)


def cross_check_mobility(path: Path, entries: list[dict], raw_axes: dict[str, np.ndarray],
                         world: dict[str, np.ndarray], object_frame: np.ndarray, notes: list[str]) -> None:
    """Compare mobility_v2.json's joint axes (object frame) with the URDF's; disagreements become notes."""
    try:
        for entry in entries:
            link = str(entry.get("link_name") or f"link_{entry.get('id')}")
            axis_data = (entry.get("jointData") or {}).get("axis")
            if link not in raw_axes or not axis_data or entry.get("joint") not in SEMANTIC_KINDS:
                continue
            direction = object_frame[:3, :3] @ np.asarray(axis_data["direction"], dtype=np.float64)
            direction /= np.linalg.norm(direction)
            cosine = float(direction @ raw_axes[link])
            if not cosine >= math.cos(math.radians(1.0)):
                notes.append(f"{path}: link {link!r}: axis differs from mobility.urdf (cosine {cosine:.4f})")
            if entry["joint"] == "hinge":
                point = object_frame[:3, :3] @ np.asarray(axis_data["origin"], dtype=np.float64) + object_frame[:3, 3]
                offset = point - world[link][:3, 3]
                distance = float(np.linalg.norm(offset - (offset @ raw_axes[link]) * raw_axes[link]))
                if not distance <= 1e-3:
                    notes.append(f"{path}: link {link!r}: hinge origin {distance:.4g} off the mobility.urdf axis")
    except (TypeError, ValueError, KeyError, AttributeError, IndexError) as exc:
        notes.append(f"{path}: not cross-checked ({type(exc).__name__}: {exc})")
