"""A camera component nested in a robot section (robot.camera: {type: ...}): lookup, validation, build."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict

from vgmvs.config import CameraSection, ConfigError, parse_run_config, resolve_run_config
from vgmvs.interfaces import Camera, Robot
from vgmvs.types import Frame


class StubCameraConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    fps: int = 30  # Hz


class StubCamera(Camera):
    def __init__(self, config: StubCameraConfig) -> None:
        self.config = config

    def start(self) -> None:
        pass

    def capture(self) -> Frame:
        return Frame(rgb=np.zeros((4, 4, 3), np.uint8), K=np.eye(3), timestamp=0.0)


class ArmConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    camera: CameraSection = CameraSection(type="stub_camera")


class Arm(Robot):  # only what the test needs: the arm builds its camera from the nested section
    T_e_c = np.eye(4)

    def __init__(self, config: ArmConfig) -> None:
        self.camera = config.camera.build()

    ee_pose = command = advance = capture = time = reset = lambda self, *a: None


@pytest.fixture
def reg(registry):
    registry.add_camera("stub_camera", StubCamera, StubCameraConfig)
    registry.add_robot("arm", Arm, ArmConfig)
    return registry


def _cfg(robot):
    return parse_run_config({"scene": {"type": "kinematic_scene"}, "robot": robot, "estimator": {"type": "oracle"}})


def test_the_nested_camera_is_validated_with_its_robot_and_built_by_it(reg):
    resolved = resolve_run_config(_cfg({"type": "arm", "camera": {"type": "stub_camera", "fps": 90}}), reg, "c.yaml")
    arm = resolved["robot"].entry.cls(resolved["robot"].config)
    assert isinstance(arm.camera, StubCamera) and arm.camera.config.fps == 90
    default = resolve_run_config(_cfg({"type": "arm"}), reg, "c.yaml")["robot"]  # the config class's default camera
    assert isinstance(default.entry.cls(default.config).camera, StubCamera)


@pytest.mark.parametrize("camera, message", [
    ({"type": "nope"}, r"c.yaml: robot.camera.type: unknown camera type 'nope'; available cameras: .*stub_camera"),
    ({"type": "stub_camera", "fsp": 90}, r"c.yaml: robot.camera.fsp: unknown field"),
    ({"type": "stub_camera", "fps": "fast"}, r"c.yaml: robot.camera.fps: "),
])
def test_a_wrong_camera_names_its_path(reg, camera, message):
    with pytest.raises(ConfigError, match=message):
        resolve_run_config(_cfg({"type": "arm", "camera": camera}), reg, "c.yaml")
