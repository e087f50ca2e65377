"""PyBullet arms take a calibrated ``mount:`` (a pose or the file `vgmvs calibrate hand-eye` wrote), as the
hardware arms do: it is the nominal T_e_c the loop uses; the simulated camera stays where it was built."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from vgmvs_pybullet.config import PandaConfig  # noqa: E402
from vgmvs_pybullet.panda import PandaRobot  # noqa: E402

from vgmvs import se3  # noqa: E402
from vgmvs.calibration.procedure import write_hand_eye  # noqa: E402

ERROR = {"mount_error_mm": [2.0, -1.5, 1.0], "mount_error_deg": [0.8, -0.6, 0.5],
         "camera": {"height": 16, "width": 16, "render": False}}


def test_a_calibrated_mount_file_becomes_the_nominal_mount_and_the_true_one_stays(tmp_path):
    plain = PandaRobot(PandaConfig(**ERROR))
    try:
        T_true, T_built = plain.T_e_c_true, plain.T_e_c
    finally:
        plain.close()
    assert se3.translation_norm(se3.inv(T_built) @ T_true) > 2e-3  # the built mount is off by the error

    path = write_hand_eye({"T_e_c": T_true.tolist()}, tmp_path / "hand_eye.yaml", ["vgmvs", "calibrate"])
    for mount in (str(path), dict(zip(("position", "quat_xyzw"), map(np.ndarray.tolist,
                                                                      se3.to_pos_quat_xyzw(T_true))))):
        robot = PandaRobot(PandaConfig(mount=mount, **ERROR))
        try:
            np.testing.assert_allclose(robot.T_e_c, T_true, atol=1e-9)  # the loop now uses the calibrated mount
            np.testing.assert_allclose(robot.T_e_c_true, T_true, atol=1e-12)  # the camera did not move
        finally:
            robot.close()


def test_mount_and_the_look_at_fields_are_exclusive():
    with pytest.raises(ValueError, match="either mount"):
        PandaConfig(mount={"position": [0, 0.05, 0]}, mount_position_e=[0.0, 0.05, 0.0])
