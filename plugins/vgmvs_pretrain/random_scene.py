"""Randomised tabletop worlds for pre-training: a textured table and a few textured objects.

These are deliberately *not* the task scenes: the model learns two-view geometry in general, and the task
scenes are only seen later, in the scene-specific adaptation (paper Sec. III-D).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vgmvs_pretrain.textures import random_texture


@dataclass
class SceneInfo:
    table_texture: str
    n_objects: int
    light_direction: tuple[float, float, float]


def _textured_quad(p, client: int, half: float, texture_id: int, z: float = 0.0) -> int:
    """A square of side 2*half metres in the plane at height z with UVs spanning the texture once."""
    vertices = [[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]]
    uvs = [[0, 0], [1, 0], [1, 1], [0, 1]]
    visual = p.createVisualShape(p.GEOM_MESH, vertices=vertices, indices=[0, 1, 2, 0, 2, 3], uvs=uvs,
                                 normals=[[0, 0, 1]] * 4, physicsClientId=client)
    body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=visual, basePosition=[0, 0, z],
                             physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=texture_id, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
    return body


def build_random_scene(client: int, rng: np.random.Generator, texture_dir: Path | None = None,
                       table_half_m: float = 0.3, max_objects: int = 12) -> SceneInfo:
    """Reset the client's world and fill it with a random tabletop centred at the world origin."""
    import cv2
    import pybullet as p

    p.resetSimulation(physicsClientId=client)
    tmp = Path(texture_dir or tempfile.mkdtemp(prefix="vgmvs_tex_"))
    tmp.mkdir(parents=True, exist_ok=True)

    def texture(size: int) -> tuple[str, int]:
        name, img = random_texture(rng, size)
        path = tmp / f"tex_{rng.integers(1 << 62):x}.png"
        cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        tex = p.loadTexture(str(path), physicsClientId=client)
        path.unlink()  # pybullet has read it; keep the folder empty
        return name, tex

    table_name, table_tex = texture(1024)
    _textured_quad(p, client, table_half_m, table_tex)
    _, floor_tex = texture(512)
    _textured_quad(p, client, 4 * table_half_m, floor_tex, z=-0.02)  # no empty background around the table
    n_objects = int(rng.integers(0, max_objects + 1))
    for _ in range(n_objects):
        kind = rng.integers(0, 3)
        size = rng.uniform(0.008, 0.05, 3)
        if kind == 0:
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=size.tolist(), physicsClientId=client)
            z = size[2]
        elif kind == 1:
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=float(size[0]), length=float(2 * size[2]),
                                         physicsClientId=client)
            z = size[2]
        else:
            visual = p.createVisualShape(p.GEOM_SPHERE, radius=float(size[0]), physicsClientId=client)
            z = size[0]
        xy = rng.uniform(-0.6, 0.6, 2) * table_half_m
        yaw = rng.uniform(-np.pi, np.pi)
        body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=visual, basePosition=[xy[0], xy[1], z],
                                 baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=client)
        if rng.random() < 0.6:
            _, tex = texture(256)
            p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=client)
        else:
            p.changeVisualShape(body, -1, rgbaColor=[*rng.uniform(0, 1, 3), 1], physicsClientId=client)
    light = rng.normal(size=3)
    light[2] = abs(light[2]) + 0.5  # light from above the table
    return SceneInfo(table_name, n_objects, tuple(float(v) for v in light / np.linalg.norm(light)))
