"""A decoder of binary glTF 2.0 (.glb) meshes in pure Python (struct), for Plateau's plain
frames (frame_format "glb") and its glb job results.

A Plateau frame holds one triangle primitive with POSITION, NORMAL and _CURVATURE (the mean
curvature per vertex) and the run's metrics in the scene's extras. Draco-compressed frames
(KHR_draco_mesh_compression, the sessions' default) cannot be decoded here: start the session
with frame_format="glb".
"""

from __future__ import annotations

import json
import struct
from typing import Any, Dict, List, Optional, Sequence

from .errors import FrameDecodeError

try:  # numpy is optional: arrays are numpy arrays when it is installed, else Python lists
    import numpy as _np
except ImportError:  # pragma: no cover - depends on the machine
    _np = None

_GLB_MAGIC = 0x46546C67  # "glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_COMPONENTS = {  # componentType -> (struct code, bytes, numpy dtype)
    5120: ("b", 1, "i1"),
    5121: ("B", 1, "u1"),
    5122: ("h", 2, "<i2"),
    5123: ("H", 2, "<u2"),
    5125: ("I", 4, "<u4"),
    5126: ("f", 4, "<f4"),
}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
DRACO_EXTENSION = "KHR_draco_mesh_compression"


def numpy_available() -> bool:
    """True when frame arrays come as numpy arrays."""
    return _np is not None


def parse_glb(data: bytes):
    """Splits a .glb into its JSON document and its BIN chunk (b"" when there is none)."""
    if len(data) < 20:
        raise FrameDecodeError(f"{len(data)} bytes is too short for a .glb")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC:
        raise FrameDecodeError("not a .glb: the magic is not 'glTF'")
    if version != 2:
        raise FrameDecodeError(f"glTF container version {version}, expected 2")
    if length > len(data):
        raise FrameDecodeError(f"the header says {length} bytes, the buffer has {len(data)}")
    offset = 12
    document = None
    binary = b""
    while offset + 8 <= length:
        chunk_length, chunk_type = struct.unpack_from("<II", data, offset)
        start = offset + 8
        end = start + chunk_length
        if end > length:
            raise FrameDecodeError("a chunk runs past the end of the .glb")
        if chunk_type == _CHUNK_JSON and document is None:
            try:
                document = json.loads(data[start:end].decode("utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as e:
                raise FrameDecodeError(f"the JSON chunk does not parse: {e}") from None
        elif chunk_type == _CHUNK_BIN and not binary:
            binary = bytes(data[start:end])
        offset = end + (-chunk_length % 4)
    if document is None:
        raise FrameDecodeError("the .glb has no JSON chunk")
    return document, binary


def _read_accessor(document: Dict[str, Any], binary: bytes, index: int, use_numpy: bool):
    """The accessor's values: a flat list (or 1-D numpy array) and the element width."""
    try:
        accessor = document["accessors"][index]
    except (KeyError, IndexError, TypeError):
        raise FrameDecodeError(f"accessor {index} does not exist") from None
    component = accessor.get("componentType")
    if component not in _COMPONENTS:
        raise FrameDecodeError(f"accessor {index}: unsupported componentType {component}")
    width = _WIDTH.get(accessor.get("type"))
    if width is None:
        raise FrameDecodeError(f"accessor {index}: unsupported type {accessor.get('type')}")
    count = int(accessor.get("count", 0))
    code, size, dtype = _COMPONENTS[component]
    if "bufferView" not in accessor:
        raise FrameDecodeError(f"accessor {index} has no bufferView (a compressed primitive?)")
    view = document["bufferViews"][accessor["bufferView"]]
    if view.get("buffer", 0) != 0:
        raise FrameDecodeError(f"accessor {index} reads an external buffer")
    element = width * size
    stride = view.get("byteStride") or element
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    end = start + (stride * (count - 1) + element if count else 0)
    if end > len(binary) or end > view.get("byteOffset", 0) + view["byteLength"]:
        raise FrameDecodeError(f"accessor {index} runs past its buffer view")
    if use_numpy:
        if stride == element:
            values = _np.frombuffer(binary, dtype=dtype, count=count * width, offset=start)
        else:
            rows = [_np.frombuffer(binary, dtype=dtype, count=width, offset=start + i * stride)
                    for i in range(count)]
            values = _np.concatenate(rows) if rows else _np.zeros(0, dtype=dtype)
        return values.astype(dtype.lstrip("<"), copy=True), width
    if stride == element:
        values = list(struct.unpack_from(f"<{count * width}{code}", binary, start))
    else:
        values = []
        for i in range(count):
            values.extend(struct.unpack_from(f"<{width}{code}", binary, start + i * stride))
    return values, width


def _rows(values, width: int, use_numpy: bool):
    if use_numpy:
        return values.reshape(-1, width)
    return [tuple(values[i:i + width]) for i in range(0, len(values), width)]


class Mesh:
    """A decoded triangle mesh.

    positions  -- N x 3 (float32 numpy array, or a list of (x, y, z) tuples)
    faces      -- M x 3 vertex indices (uint32 numpy array, or a list of (i, j, k) tuples)
    curvature  -- N mean curvatures from _CURVATURE (float32 numpy array or list), or None
    normals    -- N x 3 like positions, or None
    extras     -- the scene's extras (a Plateau frame: iteration and metrics), {} when absent
    """

    def __init__(self, positions, faces, curvature, normals, extras: Dict[str, Any]) -> None:
        self.positions = positions
        self.faces = faces
        self.curvature = curvature
        self.normals = normals
        self.extras = extras

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def face_count(self) -> int:
        return len(self.faces)

    def __repr__(self) -> str:
        return f"Mesh({self.vertex_count} vertices, {self.face_count} faces)"


def decode_glb(data: bytes, use_numpy: Optional[bool] = None) -> Mesh:
    """Decodes a plain (uncompressed) .glb holding triangle primitives into one Mesh.

    use_numpy -- None: numpy arrays when numpy is installed; True: require numpy; False: lists.
    Several primitives are concatenated (indices offset). Raises FrameDecodeError for a Draco
    frame or a malformed file.
    """
    if use_numpy is None:
        use_numpy = _np is not None
    elif use_numpy and _np is None:
        raise FrameDecodeError("use_numpy=True, but numpy is not installed")
    document, binary = parse_glb(data)
    if DRACO_EXTENSION in document.get("extensionsRequired", []):
        raise FrameDecodeError(
            "a Draco-compressed frame cannot be decoded in pure Python: start the session "
            "with frame_format='glb'")
    positions: List[Any] = []
    faces: List[Any] = []
    curvature: List[Any] = []
    normals: List[Any] = []
    has_curvature = has_normals = True
    base = 0
    for mesh in document.get("meshes", []):
        for primitive in mesh.get("primitives", []):
            if primitive.get("mode", 4) != 4:
                raise FrameDecodeError(f"primitive mode {primitive.get('mode')}: only triangles")
            attributes = primitive.get("attributes", {})
            if "POSITION" not in attributes:
                raise FrameDecodeError("a primitive without POSITION")
            p, width = _read_accessor(document, binary, attributes["POSITION"], use_numpy)
            if width != 3:
                raise FrameDecodeError("POSITION is not VEC3")
            n = len(p) // 3
            if "indices" in primitive:
                idx, _ = _read_accessor(document, binary, primitive["indices"], use_numpy)
            else:
                idx = _np.arange(n, dtype="u4") if use_numpy else list(range(n))
            if len(idx) % 3:
                raise FrameDecodeError(f"{len(idx)} indices is not a whole number of triangles")
            if use_numpy:
                idx = idx.astype("u4") + base
                if len(idx) and int(idx.max()) >= base + n:
                    raise FrameDecodeError("an index points past the vertices")
            else:
                if any(i >= n for i in idx):
                    raise FrameDecodeError("an index points past the vertices")
                idx = [i + base for i in idx]
            positions.append(p)
            faces.append(idx)
            if "_CURVATURE" in attributes:
                c, _ = _read_accessor(document, binary, attributes["_CURVATURE"], use_numpy)
                curvature.append(c)
            else:
                has_curvature = False
            if "NORMAL" in attributes:
                nn, _ = _read_accessor(document, binary, attributes["NORMAL"], use_numpy)
                normals.append(nn)
            else:
                has_normals = False
            base += n

    def join(parts: Sequence[Any], dtype: str):
        if use_numpy:
            return _np.concatenate(parts) if parts else _np.zeros(0, dtype=dtype)
        out: List[Any] = []
        for part in parts:
            out.extend(part)
        return out

    extras: Dict[str, Any] = {}
    scenes = document.get("scenes", [])
    scene_index = document.get("scene", 0)
    if 0 <= scene_index < len(scenes):
        extras = scenes[scene_index].get("extras", {}) or {}
    return Mesh(
        positions=_rows(join(positions, "f4"), 3, use_numpy),
        faces=_rows(join(faces, "u4"), 3, use_numpy),
        curvature=join(curvature, "f4") if has_curvature and positions else None,
        normals=_rows(join(normals, "f4"), 3, use_numpy) if has_normals and positions else None,
        extras=extras,
    )
