"""References drawn over a task's workspace: the targets a user could teach, not only the task's own.

A stand-in trained against one reference image learns that image, not the relative pose of two images
(``docs/stand_in.md``). Each draw here moves the task's reference camera the way a user would pick another
target in the same scene:

* the target moved along and across the approach axis (the TCP frame's x and y), or onto another body of the
  scene (a second slot, the other port, the jack), keeping the camera's height above it;
* the standoff scaled (the camera slides along its optical axis, 0.5-2x the task's distance to the look-at
  point);
* turned about the approach axis through the look-at point (any yaw), then tilted about an axis across it.

Every motion is rigid about the look-at point except the standoff, so the new reference still looks at (a
point near) the new target. Nothing here checks reachability: the views are rendered by the free-camera rig.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from vgmvs import se3


class Reference(NamedTuple):
    T_w_c0: np.ndarray  # the reference camera
    look_at: np.ndarray  # the point it looks at (world)
    kind: str  # "moved" (along/across the task's target) or "other_part:<body>"


def _rotation_about(point: np.ndarray, R: np.ndarray) -> np.ndarray:
    return se3.make(t=point) @ se3.make(R) @ se3.make(t=-point)


def other_parts(scene, look_at: np.ndarray, max_m: float) -> list[tuple[str, np.ndarray]]:
    """(name, world position) of the scene's named bodies within ``max_m`` of the look-at point (not the table,
    not the scattered parts: a user teaches a slot or a port, not a resistor)."""
    out = []
    for body in scene.spec.bodies:
        if body.name == "table" or body.name not in scene.ids:
            continue
        position = scene._T_nominal[body.name][:3, 3]
        if np.linalg.norm(position - look_at) <= max_m:
            out.append((body.name, position.copy()))
    return out


def sample_reference(T_w_c0: np.ndarray, T_e_c: np.ndarray, look_at: np.ndarray, axis_w: np.ndarray,
                     parts: list[tuple[str, np.ndarray]], spread, rng: np.random.Generator) -> Reference:
    """One reference camera drawn around the task's (``T_w_c0``, looking at ``look_at``; ``axis_w`` the task's
    approach axis in the world; ``spread`` a ReferenceSpread)."""
    axis = axis_w / np.linalg.norm(axis_w)
    T_w_e0 = T_w_c0 @ se3.inv(T_e_c)
    if parts and rng.random() < spread.p_other_part:
        name, position = parts[int(rng.integers(len(parts)))]
        shift = position - look_at
        shift -= axis * float(shift @ axis)  # across the approach axis: the camera keeps its standoff
        kind = f"other_part:{name}"
    else:
        x_w, y_w = T_w_e0[:3, 0], T_w_e0[:3, 1]
        shift = (rng.uniform(-1, 1) * spread.along_mm * x_w + rng.uniform(-1, 1) * spread.across_mm * y_w) / 1e3
        shift -= axis * float(shift @ axis)
        kind = "moved"
    target = look_at + shift
    T = se3.make(t=shift) @ T_w_c0
    lo, hi = spread.standoff
    factor = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    distance = float(np.linalg.norm(T[:3, 3] - target))
    T = se3.make(t=-(factor - 1.0) * distance * T[:3, 2]) @ T  # back along the optical axis (z forward)
    yaw = math.radians(rng.uniform(-spread.yaw_deg, spread.yaw_deg))
    T = _rotation_about(target, se3.rotvec_to_matrix(axis * yaw)) @ T
    across = np.cross(axis, rng.normal(size=3))
    across /= np.linalg.norm(across)
    tilt = math.radians(rng.uniform(0.0, spread.tilt_deg))
    T = _rotation_about(target, se3.rotvec_to_matrix(across * tilt)) @ T
    return Reference(T, target, kind)


def approach_axis_w(rig) -> np.ndarray:
    """The task's approach axis in the world: the task motion's TCP axis at the target."""
    T_w_e0 = rig.T_w_c0 @ se3.inv(rig.T_e_c)
    return T_w_e0[:3, :3] @ np.asarray(rig.scene.spec.task.axis_e, dtype=np.float64)
