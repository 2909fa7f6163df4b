"""Wavefront OBJ reading and writing for triangle meshes: liberal on input, exact on output.

Real PartNet-Mobility OBJ files come with `v//vn` faces, no texture coordinates, several `o`/`g` groups,
`mtllib`/`usemtl` lines whose .mtl files may be missing, polygons with more than three corners and, in other
exporters' files, `v/vt/vn` faces, negative (relative) indices, vertex colours, tabs, indentation, CRLF line ends,
a byte-order mark and backslash line continuations. The reader keeps only geometry: every group is merged into one mesh,
polygons are fan-triangulated, materials, normals and texture coordinates are ignored (no .mtl is ever opened),
degenerate triangles (repeated corners or zero area) and vertices no face references are dropped. Faces may refer
to vertices defined later in the file. NaN/inf coordinates, index 0 and indices beyond the vertex count are errors
naming the line. trimesh 4.x/5.x was tried and not used: it duplicates vertices per material, returns an empty mesh
for text that is no OBJ at all, and on binary garbage fails inside its encoding detection (ModuleNotFoundError:
charset_normalizer here). Common files take a vectorised path (a 500k-face file in 1-2 s on the 2-core CPU);
anything unusual is read line by line, and errors name the line. read_mesh also takes .stl / .ply (via trimesh).
"""

from __future__ import annotations

import dataclasses
import os
import re
import warnings
from pathlib import Path

import numpy as np

# Statements of the OBJ format; a file with content but none of these is not an OBJ file.
_KNOWN_STATEMENTS = frozenset(
    "v vt vn vp f l p o g s mg mtllib usemtl maplib usemap cstype deg bmat step curv curv2 surf parm trim hole "
    "scrv sp end con bevel c_interp d_interp lod shadow_obj trace_obj ctech stech call csh".split()
)


_SLIVER = 1e-10  # a triangle with |cross| below this times its squared longest edge has no area


class MeshFormatError(ValueError):
    """A mesh file that cannot be read; `detail` says what and where (line), `path` which file (may be empty)."""

    def __init__(self, detail: str, path: str | os.PathLike = ""):
        self.detail = detail
        self.path = str(path)
        super().__init__(f"{self.path}: {detail}" if self.path else detail)


@dataclasses.dataclass(frozen=True)
class TriangleMesh:
    """`vertices` (V, 3) float64 and `faces` (F, 3) int64 indices into them."""

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


def read_obj(path: str | os.PathLike) -> TriangleMesh:
    """Read an OBJ file; raises MeshFormatError naming the file (and line) for missing, binary or broken files."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MeshFormatError(f"cannot read mesh file ({exc.strerror or exc})", path) from None
    try:
        return parse_obj(data)
    except MeshFormatError as exc:
        raise MeshFormatError(exc.detail, path) from None


def read_mesh(path: str | os.PathLike) -> TriangleMesh:
    """Read a mesh file by its extension, in any case: .obj here, .stl / .ply through trimesh."""
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        return read_obj(path)
    if suffix not in (".stl", ".ply"):
        raise MeshFormatError(f"unsupported mesh format {Path(path).suffix!r} (.obj, .stl, .ply)", path)
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
        return TriangleMesh(np.asarray(mesh.vertices, np.float64).reshape(-1, 3),
                            np.asarray(mesh.faces, np.int64).reshape(-1, 3))
    except Exception as exc:  # trimesh's parsers raise anything on bad bytes
        raise MeshFormatError(f"cannot parse mesh ({type(exc).__name__}: {exc})", path) from None


def parse_obj(data: bytes) -> TriangleMesh:
    """Parse OBJ bytes into a triangle mesh (see the module docstring for what is accepted)."""
    _reject_binary(data)
    text = data.decode("utf-8", errors="replace")
    text = text[1:] if text.startswith("\ufeff") else text  # byte-order mark
    if "\t" in text:
        text = text.replace("\t", " ")
    lines = text.splitlines()
    if "\\" in text:
        lines = _join_continued(lines)
    if text.startswith(" ") or "\n " in text or "\r " in text:
        lines = [line.lstrip() for line in lines]
    fast = _parse_plain(lines)
    return fast if fast is not None else _parse_line_by_line(lines)


def _join_continued(lines: list[str]) -> list[str]:
    """Join lines ending in a backslash with the next; blank placeholders keep later line numbers right."""
    joined, carry, pending = [], "", 0
    for line in lines:
        stripped = line.rstrip()
        if stripped.endswith("\\"):
            carry += stripped[:-1] + " "
            pending += 1
            continue
        joined.append(carry + line)
        joined.extend([""] * pending)
        carry, pending = "", 0
    if pending:
        joined.append(carry)
        joined.extend([""] * (pending - 1))
    return joined


def _parse_plain(lines: list[str]) -> TriangleMesh | None:
    """Vectorised path for 'v x y z [...]' and 'f a[/..] b c ...' lines; None where it does not apply (odd
    vertices, bad tokens, index 0), and then the line-by-line parser reads the file and reports errors by line."""
    vertex_texts = [line[2:] for line in lines if line.startswith("v ")]
    face_texts = [line[2:] for line in lines if line.startswith("f ")]
    if not vertex_texts or not face_texts:
        return None
    try:
        with warnings.catch_warnings():  # older numpy warns, newer raises, on a token that is not a number
            warnings.simplefilter("ignore")
            vertices = _vertex_array(vertex_texts)
            face_text = " ".join(face_texts)
            if "/" in face_text:
                face_text = re.sub(r"/\S*", "", face_text)
            indices = np.fromstring(face_text, sep=" ", dtype=np.int64)
    except ValueError:
        return None
    if vertices is None or not np.all(np.isfinite(vertices)) or np.any(indices == 0):
        return None
    counts = np.array([len(t.split()) for t in face_texts])
    if counts.sum() != len(indices):
        return None
    if np.any(indices < 0):  # relative indices count back from the vertices defined so far
        vertex_rows = np.array([i for i, line in enumerate(lines) if line.startswith("v ")])
        face_rows = np.array([i for i, line in enumerate(lines) if line.startswith("f ")])
        before = np.repeat(np.searchsorted(vertex_rows, face_rows), counts)
        indices = np.where(indices < 0, before + indices + 1, indices)
        if np.any(indices <= 0):
            return None
    indices = indices - 1
    if len(indices) and indices.max() >= len(vertices):
        polygon = int(np.searchsorted(np.cumsum(counts), int(np.argmax(indices >= len(vertices))), side="right"))
        line_no = [i for i, line in enumerate(lines) if line.startswith("f ")][polygon] + 1
        raise MeshFormatError(f"line {line_no}: face index {int(indices.max()) + 1} exceeds the {len(vertices)} "
                              "vertices")
    return _compact(vertices, _fan(indices, counts))


def _vertex_array(vertex_texts: list[str]) -> np.ndarray | None:
    """(V, 3) positions from 'x y z [w | r g b]' texts; None when a line has fewer than 3 numbers."""
    values = np.fromstring(" ".join(vertex_texts), sep=" ", dtype=np.float64)
    if len(values) == 3 * len(vertex_texts):
        return values.reshape(-1, 3)
    counts = np.array([len(t.split()) for t in vertex_texts])
    if counts.sum() != len(values) or counts.min() < 3:
        return None
    starts = np.cumsum(counts) - counts
    return values[starts[:, None] + np.arange(3)]


def _fan(indices: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given as flat corner indices with per-polygon corner counts."""
    if np.all(counts == 3):
        return indices
    starts = np.cumsum(counts) - counts
    per_polygon = np.maximum(counts - 2, 0)
    first = np.repeat(starts, per_polygon)
    k = np.arange(per_polygon.sum()) - np.repeat(np.cumsum(per_polygon) - per_polygon, per_polygon) + 1
    return np.stack([indices[first], indices[first + k], indices[first + k + 1]], axis=1).reshape(-1)


def _parse_line_by_line(lines: list[str]) -> TriangleMesh:
    vertices: list[tuple[float, float, float]] = []
    corners: list[int] = []  # flattened fan-triangulated corner indices, 0-based
    highest = (-1, 0)  # (largest corner index, its line): forward references are checked at the end
    known = unknown = 0
    for line_no, raw in enumerate(lines, start=1):
        parts = raw.split("#", 1)[0].split()  # also drops trailing comments
        if not parts:
            continue
        head = parts[0]
        if head == "v":
            vertices.append(_parse_vertex(parts, line_no))
        elif head == "f":
            polygon = [_parse_corner(token, len(vertices), line_no) for token in parts[1:]]
            if polygon and max(polygon) > highest[0]:
                highest = (max(polygon), line_no)
            for k in range(1, len(polygon) - 1):  # fan; polygons with < 3 corners add nothing
                corners.extend((polygon[0], polygon[k], polygon[k + 1]))
        if head in _KNOWN_STATEMENTS:
            known += 1
        else:
            unknown += 1
    if known == 0 and unknown > 0:
        raise MeshFormatError("not an OBJ file: no vertex, face or group statement found")
    if highest[0] >= len(vertices):
        raise MeshFormatError(f"line {highest[1]}: face index {highest[0] + 1} exceeds the {len(vertices)} vertices")
    return _compact(np.asarray(vertices, dtype=np.float64).reshape(-1, 3), corners)


def _reject_binary(data: bytes) -> None:
    if b"\x00" in data:
        raise MeshFormatError("binary data (NUL bytes), not a text OBJ file")
    sample = data[:65536]
    controls = sum(sample.count(bytes([c])) for c in range(32) if c not in (9, 10, 11, 12, 13))
    if sample and controls > 0.01 * len(sample):
        raise MeshFormatError("binary data (control bytes), not a text OBJ file")


def _parse_vertex(parts: list[str], line_no: int) -> tuple[float, float, float]:
    if len(parts) < 4:  # 'v x y z' plus optional w or r g b, which are ignored
        raise MeshFormatError(f"line {line_no}: vertex needs 3 coordinates, got {len(parts) - 1}")
    try:
        x, y, z = float(parts[1]), float(parts[2]), float(parts[3])
    except ValueError:
        raise MeshFormatError(f"line {line_no}: vertex coordinates are not numbers: {' '.join(parts[1:4])!r}") from None
    if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
        raise MeshFormatError(f"line {line_no}: vertex coordinate is not finite: {' '.join(parts[1:4])!r}")
    return x, y, z


def _parse_corner(token: str, vertex_count: int, line_no: int) -> int:
    """A face corner 'i', 'i/t', 'i//n' or 'i/t/n' -> 0-based vertex index (negative = relative to the count so far)."""
    try:
        index = int(token.split("/", 1)[0])
    except ValueError:
        raise MeshFormatError(f"line {line_no}: face corner {token!r} is not an index") from None
    if index == 0:
        raise MeshFormatError(f"line {line_no}: face index 0 (OBJ indices start at 1)")
    if index < 0:
        resolved = vertex_count + index
        if resolved < 0:
            raise MeshFormatError(f"line {line_no}: relative face index {index} before the first vertex")
        return resolved
    return index - 1


def _compact(vertices: np.ndarray, corners) -> TriangleMesh:
    """Drop degenerate triangles (repeated corners, or zero area: collinear or coincident corners) and the
    vertices no face uses. Zero area means twice the area is below 1e-10 of the squared longest edge."""
    faces = np.asarray(corners, dtype=np.int64).reshape(-1, 3)
    proper = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[proper]
    if len(faces):
        corner = vertices[faces]
        edges = corner[:, [1, 2, 0]] - corner
        cross = np.cross(edges[:, 0], -edges[:, 2])
        longest = np.einsum("fki,fki->fk", edges, edges).max(axis=1)
        faces = faces[np.einsum("fi,fi->f", cross, cross) > (_SLIVER * longest) ** 2]
    if len(faces) == 0:
        return TriangleMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    used, remapped = np.unique(faces, return_inverse=True)
    return TriangleMesh(vertices[used], remapped.reshape(-1, 3).astype(np.int64))


def obj_text(vertices: np.ndarray, faces: np.ndarray, comment: str = "") -> str:
    """OBJ text for a triangle mesh; coordinates are written with 17 significant digits so they read back exactly."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"face indices must lie in [0, {len(vertices)}), got [{faces.min()}, {faces.max()}]")
    if not np.all(np.isfinite(vertices)):
        raise ValueError("vertices must be finite")
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices.tolist()]
    lines += [f"f {a} {b} {c}" for a, b, c in (faces + 1).tolist()]
    return "\n".join(lines) + "\n"
