"""How visible is a tilt about the target in a task scene's wrist view? (a diagnostic, issue 13)

An orbit about the scene's look-at point (rotate the camera by θ and move it so the point stays where the
reference sees it) leaves the target in place; only what lies at another depth moves. This renders the
reference and such orbits with the free-camera rig, at the model's input size, and prints the mean absolute
change of the image (grey levels, 0-255) beside that of small sideways and forward translations. An orbit
that changes the image less than a fraction of a millimetre of translation cannot be told from the goal by any
model at that input: the scene, not the training, sets the floor.

    python scripts/orbit_visibility.py configs/cable_picking.yaml [configs/ram_insertion.yaml ...]
"""

import sys

import cv2
import numpy as np
from vgmvs_pretrain.scene_rig import TaskSceneRig

from vgmvs import se3

MODEL_WH = (160, 128)  # the estimator's input for the 240x320 camera (long_side 160), cv2 order
ORBIT_DEG = (0.5, 1.0, 2.0, 4.0)
TRANSLATION_MM = (0.3, 1.0, 3.0)


def report(run_config: str) -> str:
    rig = TaskSceneRig(run_config)
    try:
        def view(T_c0_c: np.ndarray) -> np.ndarray:
            rgb = rig.render(rig.T_w_c0 @ T_c0_c)[0]
            return cv2.resize(rgb, MODEL_WH, interpolation=cv2.INTER_AREA).astype(np.float32)

        reference = view(np.eye(4))
        p = (se3.inv(rig.T_w_c0) @ np.append(rig.look_at, 1.0))[:3]  # look-at point, reference camera frame
        lines = [f"{run_config}: look-at point {p[2] * 1e3:.0f} mm ahead; mean |image change| at {MODEL_WH[1]}x"
                 f"{MODEL_WH[0]}, grey levels"]
        for name, axis in (("about x (image rows)", (1.0, 0.0, 0.0)), ("about y (image columns)", (0.0, 1.0, 0.0))):
            cells = []
            for deg in ORBIT_DEG:
                R = se3.rotvec_to_matrix(np.asarray(axis) * np.radians(deg))
                orbit = se3.make(R, p - R @ p)  # x -> R (x - p) + p: p stays put
                cells.append(f"{deg:g}° ({se3.translation_norm(orbit) * 1e3:.1f} mm) "
                             f"{np.abs(view(orbit) - reference).mean():.2f}")
            lines.append(f"  orbit {name}: " + ", ".join(cells))
        for name, axis in (("sideways", (1.0, 0.0, 0.0)), ("forward", (0.0, 0.0, 1.0))):
            moves = [se3.make(np.eye(3), np.asarray(axis) * mm * 1e-3) for mm in TRANSLATION_MM]
            cells = [f"{mm:g} mm {np.abs(view(T) - reference).mean():.2f}" for mm, T in zip(TRANSLATION_MM, moves)]
            lines.append(f"  translation {name}: " + ", ".join(cells))
        return "\n".join(lines)
    finally:
        rig.close()


if __name__ == "__main__":
    for config in sys.argv[1:] or ["configs/cable_picking.yaml"]:
        print(report(config))
