"""The pure-Python .glb decoder, on hand-built files and on a real server's frames."""

from __future__ import annotations

import json
import struct

import pytest

from plateau_client import FrameDecodeError, decode_glb, numpy_available


def build_glb(document, binary: bytes) -> bytes:
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def square(interleaved: bool):
    """Two triangles over the unit square; positions and curvature interleaved or not."""
    positions = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    curvature = [0.5, -0.5, 0.25, 2.0]
    indices = [0, 1, 2, 0, 2, 3]
    if interleaved:  # one view, stride 16: x y z H per vertex
        data = b"".join(struct.pack("<4f", *p, c) for p, c in zip(positions, curvature))
        views = [{"buffer": 0, "byteOffset": 0, "byteLength": 64, "byteStride": 16}]
        pos = {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4}
        crv = {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "type": "SCALAR", "count": 4}
    else:
        data = struct.pack("<12f", *[v for p in positions for v in p]) + struct.pack("<4f", *curvature)
        views = [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                 {"buffer": 0, "byteOffset": 48, "byteLength": 16}]
        pos = {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4}
        crv = {"bufferView": 1, "componentType": 5126, "type": "SCALAR", "count": 4}
    index_offset = len(data)
    data += struct.pack("<6H", *indices)
    views.append({"buffer": 0, "byteOffset": index_offset, "byteLength": 12})
    idx = {"bufferView": len(views) - 1, "componentType": 5123, "type": "SCALAR", "count": 6}
    document = {
        "asset": {"version": "2.0"}, "scene": 0,
        "scenes": [{"nodes": [0], "extras": {"iteration": 7}}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "_CURVATURE": 1}, "indices": 2}]}],
        "buffers": [{"byteLength": len(data)}], "bufferViews": views, "accessors": [pos, crv, idx],
    }
    return build_glb(document, data), positions, curvature, indices


MODES = [False] + ([True] if numpy_available() else [])


@pytest.mark.parametrize("use_numpy", MODES)
@pytest.mark.parametrize("interleaved", [False, True])
def test_decode_a_hand_built_glb(use_numpy, interleaved):
    glb, positions, curvature, indices = square(interleaved)
    mesh = decode_glb(glb, use_numpy=use_numpy)
    got_p = mesh.positions.tolist() if use_numpy else mesh.positions
    got_f = mesh.faces.tolist() if use_numpy else mesh.faces
    got_c = mesh.curvature.tolist() if use_numpy else mesh.curvature
    assert [tuple(p) for p in got_p] == [tuple(float(v) for v in p) for p in positions]
    assert [tuple(f) for f in got_f] == [tuple(indices[:3]), tuple(indices[3:])]
    assert got_c == curvature
    assert mesh.normals is None
    assert mesh.extras == {"iteration": 7}
    assert (mesh.vertex_count, mesh.face_count) == (4, 2)


def test_numpy_is_there_in_the_test_environment():
    # docker/install-deps.sh installs python3-numpy, so both decoder paths are tested here.
    assert numpy_available()


def test_malformed_and_draco_files_are_refused():
    glb, *_ = square(False)
    with pytest.raises(FrameDecodeError):
        decode_glb(b"glTF")
    with pytest.raises(FrameDecodeError):
        decode_glb(b"GLTF" + glb[4:])
    with pytest.raises(FrameDecodeError):
        decode_glb(glb[:-8])  # the header's length runs past the data
    document = {"asset": {"version": "2.0"}, "extensionsRequired": ["KHR_draco_mesh_compression"],
                "extensionsUsed": ["KHR_draco_mesh_compression"]}
    with pytest.raises(FrameDecodeError, match="frame_format='glb'"):
        decode_glb(build_glb(document, b""))


def test_both_decoders_agree_on_a_servers_frame(client):
    from test_jobs import catenoid
    with client.session(catenoid(vertices=300)) as s:
        frame = s.wait_for("frame", timeout=30)
    plain = decode_glb(frame.data, use_numpy=False)
    assert plain.vertex_count == frame.status["vertices"]
    # Frames leave normals out unless the session asks for them.
    assert len(plain.curvature) == plain.vertex_count and plain.normals is None
    if numpy_available():
        fast = decode_glb(frame.data, use_numpy=True)
        assert fast.positions.tolist() == [list(p) for p in plain.positions]
        assert fast.faces.tolist() == [list(f) for f in plain.faces]
        assert fast.curvature.tolist() == plain.curvature
    with client.session(catenoid(vertices=300), normals=True) as s:
        frame = s.wait_for("frame", timeout=30)
    with_normals = decode_glb(frame.data, use_numpy=False)
    assert with_normals.normals is not None
    assert len(with_normals.normals) == with_normals.vertex_count


def test_the_installed_package_is_under_test():
    # ctest runs these tests from the venv it installed clients/python into.
    import os
    import sys
    import plateau_client
    venv = os.environ.get("PLATEAU_EXPECT_VENV")
    if venv:
        assert os.path.realpath(plateau_client.__file__).startswith(os.path.realpath(venv))
        assert os.path.realpath(sys.prefix) == os.path.realpath(venv)
