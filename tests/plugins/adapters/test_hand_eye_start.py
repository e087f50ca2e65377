"""The calibration file (`vgmvs calibrate hand-eye --out FILE`) as the fine-tune's hand–eye start and as
`vgmvs adapt`'s calibrated mount."""

import json

import numpy as np
import pytest
import yaml
from adapters_helpers import adapt_cli, collect_kinematic
from vgmvs_adapters.finetune_config import FinetuneConfig
from vgmvs_adapters.train import _initial_T_e_c
from vgmvs_reference import KinematicRobot, KinematicRobotConfig

from vgmvs import se3
from vgmvs.calibration.procedure import write_hand_eye


def test_finetune_reads_the_hand_eye_start_from_the_file(tmp_path):
    """train.T_e_c_init: a calibration file is the fine-tune's hand–eye start; another string is refused."""
    T = se3.make(se3.rotvec_to_matrix(np.array([0.0, 0.3, 1.5])), [0.06, 0.0, -0.09])
    path = write_hand_eye({"T_e_c": T.tolist()}, tmp_path / "he.yaml")
    cfg = FinetuneConfig.model_validate({"train": {"T_e_c_init": str(path)}})
    assert np.allclose(_initial_T_e_c(cfg, np.eye(4)), T)
    assert np.allclose(_initial_T_e_c(FinetuneConfig(), T), np.eye(4))  # the default stays the paper's
    with pytest.raises(ValueError, match="hand-eye file"):
        FinetuneConfig.model_validate({"train": {"T_e_c_init": "nominl"}})


def test_adapt_takes_the_calibrated_mount_from_the_file(tmp_path):
    """`vgmvs adapt` with `T_e_c: he.yaml` (relative to the config): given the true mount, the Sim(3) fit finds no
    mount rotation left; given the dataset's nominal one, it finds the mount error."""
    mount_err = (2.0, -3.0, 1.0)
    data = collect_kinematic(tmp_path / "data", n=40, mount_error_deg=mount_err)
    T_true = KinematicRobot(KinematicRobotConfig(mount_error_deg=mount_err)).T_e_c_true
    write_hand_eye({"T_e_c": T_true.tolist()}, tmp_path / "cfg" / "he.yaml")
    cfg = {"estimator": {"type": "oracle", "scale": 0.37, "metric": False},
           "adapter": {"type": "sim3", "val_fraction": 0.2, "val_block": 5}}
    for name, extra in (("nominal", {}), ("calibrated", {"T_e_c": "he.yaml"})):
        (tmp_path / "cfg" / f"{name}.yaml").write_text(yaml.safe_dump({**cfg, **extra}))
        out = tmp_path / f"{name}.json"
        assert adapt_cli(["adapt", str(tmp_path / "cfg" / f"{name}.yaml"), "--dataset", str(data),
                          "--out", str(out)]) == 0
        rotvec = np.array(json.loads(out.read_text())["R_rotvec_deg"])
        expected = np.zeros(3) if name == "calibrated" else np.array(mount_err)
        np.testing.assert_allclose(rotvec, expected, atol=1e-5)
