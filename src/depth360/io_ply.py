"""PLY point clouds (``binary_little_endian`` or ``ascii``): ``x y z`` float32 and ``red green blue`` uchar.

:func:`write_ply` writes the vertex-only files of ``python -m depth360.predict``; :func:`read_ply` reads
them back (and any vertex-only PLY with float ``x y z`` and optional uchar colours, in either format),
for the tests, the notebooks and quick checks without a viewer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}


def write_ply(
    path: str | Path,
    points: np.ndarray,
    colors: np.ndarray | None = None,
    *,
    binary: bool = True,
    comments: tuple[str, ...] = (),
) -> Path:
    """Write ``points (N, 3)`` (float32) and optional ``colors (N, 3)`` (uint8 RGB) as a PLY file.

    Raises:
        ValueError: shapes that are not ``(N, 3)``, or non-finite points (naming the count).
    """
    path = Path(path)
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points: expected shape (N, 3), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError(
            f"points: {int((~np.isfinite(pts)).any(1).sum())} non-finite points; mask them first"
        )
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if colors is not None:
        cols = np.asarray(colors)
        if cols.shape != pts.shape:
            raise ValueError(f"colors: expected shape {pts.shape} (uint8 RGB per point), got {cols.shape}")
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    data = np.empty(len(pts), dtype=fields)
    data["x"], data["y"], data["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if colors is not None:
        cols = np.clip(np.asarray(colors), 0, 255).astype(np.uint8)
        data["red"], data["green"], data["blue"] = cols[:, 0], cols[:, 1], cols[:, 2]
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0"]
    header += [f"comment {c}" for c in comments]
    header += [f"element vertex {len(pts)}", "property float x", "property float y", "property float z"]
    if colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    header.append("end_header")
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            fh.write(data.tobytes())
        elif len(pts):
            fmt = ["%.7g"] * 3 + (["%d"] * 3 if colors is not None else [])
            rows = np.column_stack(
                [pts.astype(np.float64)] + ([cols.astype(np.int64)] if colors is not None else [])
            )
            np.savetxt(fh, rows, fmt=" ".join(fmt))
    return path


def read_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a vertex PLY: ``points (N, 3)`` float32 and ``colors (N, 3)`` uint8 (or None).

    Raises:
        ValueError: not a PLY file, an unsupported format or property, or a truncated body (naming the
            file).
    """
    path = Path(path)
    raw = path.read_bytes()
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file (no 'ply' magic / end_header)")
    body_start = raw.index(b"\n", end) + 1
    lines = raw[:end].decode("ascii", errors="replace").splitlines()
    fmt, count, props, element = None, 0, [], None
    for line in lines[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            element = parts[1]
            if element == "vertex":
                count = int(parts[2])
        elif parts[0] == "property" and element == "vertex":
            if parts[1] == "list" or parts[1] not in _PLY_TYPES:
                raise ValueError(f"{path}: unsupported vertex property {' '.join(parts[1:])!r}")
            props.append((parts[2], _PLY_TYPES[parts[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"{path}: unsupported PLY format {fmt!r}")
    names = [n for n, _ in props]
    if not {"x", "y", "z"} <= set(names):
        raise ValueError(f"{path}: vertex properties {names} lack x, y, z")
    if fmt == "ascii":
        text = raw[body_start:].decode("ascii").split()
        values = np.array(text[: count * len(props)], dtype=np.float64).reshape(-1, len(props))
        if len(values) != count:
            raise ValueError(f"{path}: {len(values)} vertices in the body, the header says {count}")
        table = {n: values[:, i] for i, n in enumerate(names)}
    else:
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(n, order + t) for n, t in props])
        if len(raw) - body_start < count * dtype.itemsize:
            raise ValueError(f"{path}: truncated body ({len(raw) - body_start} bytes for {count} vertices)")
        arr = np.frombuffer(raw, dtype=dtype, count=count, offset=body_start)
        table = {n: arr[n] for n in names}
    points = np.stack([table["x"], table["y"], table["z"]], axis=1).astype(np.float32)
    colors = None
    if {"red", "green", "blue"} <= set(names):
        colors = np.stack([table["red"], table["green"], table["blue"]], axis=1).astype(np.uint8)
    return points, colors


__all__ = ["read_ply", "write_ply"]
