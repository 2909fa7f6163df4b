"""The geometry pieces of each URDF link of a PartNet-Mobility object: which <visual>/<collision> elements are
used (de-duplicated; their union when they share pieces, else the visuals), mesh files resolved inside the folder,
read once each, and turned into Pieces in the link's own frame.

A missing mesh file or an empty mesh is skipped with a note (as SAPIEN does); an unreadable one raises
ObjectFormatError naming the file and the link.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gamma_jax.objects.obj_io import MeshFormatError, TriangleMesh, read_mesh
from gamma_jax.objects.types import Piece
from gamma_jax.objects.urdf import ObjectFormatError, UrdfGeometry, UrdfModel, resolve_mesh_file


def link_pieces(folder: Path, model: UrdfModel, order: list[str],
                notes: list[str]) -> tuple[dict[str, list[Piece]], dict[str, list[str]]]:
    """Each URDF link's pieces in its own frame (see the module docstring for which), and why pieces were skipped."""
    files: dict[str, Path | None] = {}
    meshes: dict[Path, TriangleMesh] = {}
    pieces, problems = {}, {}
    for name in order:
        link = model.link(name)
        where = f"{model.path}: link {name!r}"
        visuals, collisions = (_keyed(g, files, folder, where, notes) for g in (link.visuals, link.collisions))
        pieces[name], problems[name] = [], []
        for g, path in _choose_geometry(visuals, collisions, where, notes):
            if g.kind == "mesh" and path is None:
                problem = f"{folder / g.filename.strip()}: link {name!r}: mesh file not found"
            elif g.kind == "mesh" and _mesh(path, name, meshes).empty:
                problem = f"{path}: link {name!r}: mesh has no faces"
            else:
                pieces[name].append(_piece(g, path, meshes))
                continue
            problems[name].append(problem)
            notes.append(f"{problem}, piece skipped")
    return pieces, problems


def _keyed(geometries: tuple[UrdfGeometry, ...], files: dict[str, Path | None], folder: Path, where: str,
           notes: list[str]) -> dict[tuple, tuple[UrdfGeometry, Path | None]]:
    """{identity: (geometry, mesh file or None)}, first of each identity: same resolved file (or primitive), same
    scale, same origin. `files` caches name resolution, so each repaired name is noted once."""
    out = {}
    for g in geometries:
        if g.kind == "mesh" and g.filename not in files:
            files[g.filename] = resolve_mesh_file(folder, g.filename, where, notes)
        path = files.get(g.filename) if g.kind == "mesh" else None
        identity = str(path) if path is not None else g.filename.strip()
        out.setdefault((g.kind, identity, g.size, g.mesh_scale, np.round(g.pose, 9).tobytes()), (g, path))
    return out


def _choose_geometry(visuals: dict, collisions: dict, where: str, notes: list[str]) -> list:
    """Union of visuals and collisions when they share pieces, else the visuals (or whichever list exists)."""
    if not visuals or not collisions:
        return list((visuals or collisions).values())
    if not visuals.keys() & collisions.keys():
        notes.append(f"{where}: visual and collision pieces differ; the {len(visuals)} visual piece(s) used")
        return list(visuals.values())
    for kind, twin, extra in (("visual", "collision", visuals.keys() - collisions.keys()),
                              ("collision", "visual", collisions.keys() - visuals.keys())):
        if extra:
            notes.append(f"{where}: {len(extra)} {kind} piece(s) without a {twin} twin kept")
    return list(visuals.values()) + [g for key, g in collisions.items() if key not in visuals]


def _mesh(path: Path, link: str, meshes: dict[Path, TriangleMesh]) -> TriangleMesh:
    if path not in meshes:
        try:
            meshes[path] = read_mesh(path)
        except MeshFormatError as exc:
            raise ObjectFormatError(f"{path}: link {link!r}: {exc.detail}") from None
    return meshes[path]


def _piece(g: UrdfGeometry, path: Path | None, meshes: dict[Path, TriangleMesh]) -> Piece:
    """A Piece in the link frame (meshes already read into `meshes`)."""
    rgba = g.rgba if g.rgba is not None else Piece.rgba
    name = g.name or (Path(g.filename.strip().replace("\\", "/")).stem if g.filename else g.kind)
    if g.kind != "mesh":
        return Piece(g.kind, g.pose, size=g.size, name=name, rgba=rgba)
    mesh = meshes[path]
    vertices = mesh.vertices * np.asarray(g.mesh_scale)
    faces = mesh.faces if np.prod(np.sign(g.mesh_scale)) > 0 else mesh.faces[:, ::-1].copy()  # mirrored: keep winding
    return Piece("mesh", g.pose, vertices=vertices, faces=faces, name=name, source=g.filename.strip(), rgba=rgba)

