"""Scene building: seeded procedural textures that give ORB many features, bodies per block."""

import math

import cv2
import numpy as np
import pybullet as p
import pytest

from flie_bt.backends.pybullet.camera import CameraParams, D455Camera
from flie_bt.backends.pybullet.scene import block_texture, build_scene, ground_texture
from flie_bt.backends.pybullet.world import world_from_text
from flie_bt.perception.camera import optical_pose, rotation_rpy

FACE = """
start: {position: [0, 0]}
ground: {texture: false}
structures:
  - name: face
    texture: TEXTURE
    walls:
      - {origin: [1.5, -1.2], yaw_deg: 90, length: 2.4, height: 1.8}
"""


def test_textures_are_seeded_and_differ_between_blocks():
    np.testing.assert_array_equal(block_texture(3), block_texture(3))
    assert np.mean(block_texture(3) != block_texture(4)) > 0.5
    assert block_texture(3, size=128).shape == (128, 128, 3)
    assert ground_texture(1).dtype == np.uint8


def _keypoints(texture, tmp_path):
    client = p.connect(p.DIRECT)
    try:
        world = world_from_text(FACE.replace("TEXTURE", texture))
        bodies = build_scene(client, world, tmp_path / texture)
        assert len(bodies.structure_of) == 4 * 6
        cam = D455Camera(client, CameraParams(noise=0.0))
        _, rgb = cam.render(optical_pose(np.array([0.0, 0.0, 0.9]), rotation_rpy(0, 0, 0)))
    finally:
        p.disconnect(physicsClientId=client)
    orb = cv2.ORB_create(nfeatures=5000)
    return len(orb.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None))


def test_textured_blocks_give_orb_many_more_keypoints_than_plain_ones(tmp_path):
    textured = _keypoints("pattern", tmp_path)
    plain = _keypoints("plain", tmp_path)
    assert textured >= 1000  # the paper's D455 saw ~1700 on textured boxes
    assert textured > 3 * plain


def test_blocks_are_placed_and_named(tmp_path):
    client = p.connect(p.DIRECT)
    try:
        world = world_from_text(
            "start: {position: [0, 0]}\nstructures:\n  - name: s\n    blocks:\n"
            "      - {center: [2, 1, 0.5], size: [1, 0.5, 1], yaw_deg: 30}\n"
        )
        bodies = build_scene(client, world, tmp_path)
        (body,) = bodies.structure_of
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=client)
        assert pos == pytest.approx((2, 1, 0.5))
        assert p.getEulerFromQuaternion(quat)[2] == pytest.approx(math.radians(30))
        assert bodies.structure_of[body] == "s"
    finally:
        p.disconnect(physicsClientId=client)
