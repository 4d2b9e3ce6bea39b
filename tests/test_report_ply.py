"""PLY writer/reader: binary and ASCII, clouds and meshes, and headers CloudCompare reads."""

from __future__ import annotations

import numpy as np
import pytest

from flie_bt.report.ply import read_ply, write_ply

RNG = np.random.default_rng(3)
POINTS = RNG.normal(size=(50, 3))
FACES = RNG.integers(0, 50, size=(20, 3))
COLORS = RNG.integers(0, 256, size=(50, 3)).astype(np.uint8)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("double", [True, False])
def test_round_trip(tmp_path, binary, double):
    path = write_ply(
        tmp_path / "m.ply", POINTS, FACES, COLORS, binary=binary, double=double, comments=("hi",)
    )
    ply = read_ply(path)
    tol = 0 if double else 1e-6
    np.testing.assert_allclose(ply.vertices, POINTS, atol=tol * 10, rtol=tol)
    np.testing.assert_array_equal(ply.faces, FACES)
    np.testing.assert_array_equal(ply.colors, COLORS)
    assert ply.comments == ("hi",)


def test_cloud_header_is_the_standard_layout(tmp_path):
    path = write_ply(tmp_path / "c.ply", POINTS)
    head = path.read_bytes().split(b"end_header\n")[0].decode()
    assert head.splitlines() == [
        "ply",
        "format binary_little_endian 1.0",
        "element vertex 50",
        "property float x",
        "property float y",
        "property float z",
    ]
    assert path.stat().st_size == len(head) + len("end_header\n") + 50 * 12
    ply = read_ply(path)
    assert ply.faces is None and ply.colors is None


def test_empty_cloud_and_float_colours(tmp_path):
    assert len(read_ply(write_ply(tmp_path / "e.ply", np.zeros((0, 3)))).vertices) == 0
    ply = read_ply(write_ply(tmp_path / "f.ply", POINTS[:2], colors=np.array([[1.0, 0, 0], [0, 0.5, 0]])))
    assert ply.colors.tolist() == [[255, 0, 0], [0, 128, 0]]


def test_reads_foreign_variants(tmp_path):
    """Quads, vertex_index, extra properties and big-endian data, as other tools write them."""
    text = (
        "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 4\nproperty double x\n"
        "property double y\nproperty double z\nproperty float intensity\nelement face 1\n"
        "property list uchar uint vertex_index\nend_header\n"
        "0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n"
    )
    (tmp_path / "q.ply").write_text(text)
    ply = read_ply(tmp_path / "q.ply")
    assert ply.faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    header = b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
    header += b"property float z\nend_header\n"
    (tmp_path / "b.ply").write_bytes(header + np.arange(6, dtype=">f4").tobytes())
    np.testing.assert_array_equal(read_ply(tmp_path / "b.ply").vertices, [[0, 1, 2], [3, 4, 5]])


def test_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="out of range"):
        write_ply(tmp_path / "x.ply", POINTS[:3], [[0, 1, 3]])
    (tmp_path / "n.ply").write_text("solid nope\n")
    with pytest.raises(ValueError, match="not a PLY"):
        read_ply(tmp_path / "n.ply")
