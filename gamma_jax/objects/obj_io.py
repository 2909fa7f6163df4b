"""Wavefront OBJ reading and writing for triangle meshes: liberal on input, exact on output.

Real PartNet-Mobility OBJ files come with `v//vn` faces, no texture coordinates, several `o`/`g` groups,
`mtllib`/`usemtl` lines whose .mtl files may be missing, polygons with more than three corners and, in other
exporters' files, negative (relative) indices. The reader keeps only geometry: every group is merged into one mesh,
polygons are fan-triangulated, materials, normals and texture coordinates are ignored (no .mtl is ever opened), and
vertices no face references are dropped. trimesh 4.x/5.x was tried and not used: it duplicates vertices per material,
returns an empty mesh for text that is no OBJ at all, and on binary garbage fails inside its encoding detection
(ModuleNotFoundError: charset_normalizer here). Common files take a vectorised path; anything unusual is read line
by line, and errors name the line.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import numpy as np

# Statements of the OBJ format; a file with content but none of these is not an OBJ file.
_KNOWN_STATEMENTS = frozenset(
    "v vt vn vp f l p o g s mg mtllib usemtl maplib usemap cstype deg bmat step curv curv2 surf parm trim hole "
    "scrv sp end con bevel c_interp d_interp lod shadow_obj trace_obj ctech stech call csh".split()
)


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


def parse_obj(data: bytes) -> TriangleMesh:
    """Parse OBJ bytes into a triangle mesh (see the module docstring for what is accepted)."""
    _reject_binary(data)
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines()
    fast = _parse_plain(lines)
    return fast if fast is not None else _parse_line_by_line(lines)


def _parse_plain(lines: list[str]) -> TriangleMesh | None:
    """Vectorised path for the common case ('v x y z' lines, positive face indices); None where it does not apply,
    and then the line-by-line parser reads the file and reports errors by line."""
    if any(line[:1] in (" ", "\t") or line[:2] in ("v\t", "f\t") for line in lines):
        return None  # indented or tab-separated statements: the prefix filter below would miss them
    vertex_texts = [line[2:] for line in lines if line.startswith("v ")]
    face_texts = [line[2:] for line in lines if line.startswith("f ")]
    if not vertex_texts or not face_texts:
        return None
    try:
        vertices = np.fromstring(" ".join(vertex_texts), sep=" ", dtype=np.float64)
        face_text = " ".join(face_texts)
        if "/" in face_text:
            face_text = re.sub(r"/\S*", "", face_text)
        indices = np.fromstring(face_text, sep=" ", dtype=np.int64)
    except ValueError:
        return None
    if len(vertices) != 3 * len(vertex_texts) or not np.all(np.isfinite(vertices)) or np.any(indices <= 0):
        return None
    counts = np.array([len(t.split()) for t in face_texts])
    if counts.sum() != len(indices):
        return None
    return _compact(vertices.reshape(-1, 3), _fan(indices - 1, counts))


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
    corners: list[int] = []  # flattened fan-triangulated corner indices, 1-based absolute or already resolved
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
            for k in range(1, len(polygon) - 1):  # fan; polygons with < 3 corners add nothing
                corners.extend((polygon[0], polygon[k], polygon[k + 1]))
        if head in _KNOWN_STATEMENTS:
            known += 1
        else:
            unknown += 1
    if known == 0 and unknown > 0:
        raise MeshFormatError("not an OBJ file: no vertex, face or group statement found")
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
    """Drop triangles with repeated corners and vertices no face uses; check indices are in range."""
    faces = np.asarray(corners, dtype=np.int64).reshape(-1, 3)
    if len(faces) and faces.max() >= len(vertices):
        raise MeshFormatError(f"face index {int(faces.max()) + 1} exceeds the {len(vertices)} vertices")
    proper = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[proper]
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


def write_obj(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, comment: str = "") -> Path:
    """Write a triangle mesh as OBJ (no materials, no normals) and return the path."""
    path = Path(path)
    path.write_text(obj_text(vertices, faces, comment), encoding="utf-8")
    return path
