"""``vgmvs robot check`` on a PyBullet config and on the fakes (robot clock: simulated either way)."""

from __future__ import annotations

import json

import pytest
import yaml

from vgmvs.cli import main

MOUNT = {"position": [0.0, 0.06, 0.02], "quat_xyzw": [0.0, 0.0, 0.0, 1.0]}


def test_on_a_pybullet_config(capsys):
    assert main(["robot", "check", "ram_insertion_oracle", "--frames", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["robot"] == "ThorRobot" and report["image_hw"] == [240, 320]
    assert report["camera_rate_hz"] is None  # simulated time does not pass while frames are grabbed
    # the PyBullet camera stamps frames at the middle of its 2 ms exposure
    assert report["exposure_to_command_ms"]["median"] == pytest.approx(1.0, abs=1e-6)
    assert main(["robot", "check", "ram_insertion_oracle", "--frames", "2"]) == 0
    assert "capture to command (exposure to command sent): median 1.0 ms" in capsys.readouterr().out


@pytest.mark.parametrize("robot", [
    {"type": "franka", "host": "127.0.0.1", "mount": MOUNT, "camera": {"type": "fake_camera", "fps": 90}},
    {"type": "ur", "host": "127.0.0.1", "mount": MOUNT, "camera": {"type": "fake_camera", "fps": 90}},
])
def test_on_the_fakes_it_measures_the_camera_rate_and_latency(fake_franky, ur_box, hw_registry, monkeypatch,
                                                              tmp_path, capsys, robot):
    from vgmvs import plugins

    monkeypatch.setattr(plugins, "_DEFAULT", hw_registry)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"robot": robot, "loop": {"rate_hz": 30}}))
    assert main(["robot", "check", str(path), "--frames", "6", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["camera_rate_hz"] == pytest.approx(90.0, rel=1e-6)  # the fake camera's 90 Hz, back to back
    # its 4 ms latency; with the ur fake the simulated clock moves in whole 2 ms RTDE periods (fakes.SimClock)
    slack = 1e-6 if robot["type"] == "franka" else 2.0
    assert 4.0 - 1e-6 <= report["exposure_to_frame_ms"]["median"] <= 4.0 + slack
    assert 4.0 - 1e-6 <= report["exposure_to_command_ms"]["median"] <= 4.0 + slack
    assert report["tcp_position_m"] == pytest.approx([0.45, 0.0, 0.35], abs=1e-9)
    if robot["type"] == "franka":  # it held the measured pose: every move targets it
        assert len(fake_franky.last.moves) == 6
    else:
        assert ur_box.servo and all(p[:3] == pytest.approx([0.45, 0.0, 0.35], abs=1e-9) for _, p, _ in ur_box.servo)


def test_a_robot_that_cannot_connect_is_one_line(fake_franky, hw_registry, monkeypatch, tmp_path, capsys):
    import franky

    from vgmvs import plugins

    def refuse(*args, **kwargs):
        raise franky.NetworkException("libfranka: Connection timeout")

    monkeypatch.setattr(plugins, "_DEFAULT", hw_registry)
    monkeypatch.setattr(franky, "Robot", refuse)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"robot": {"type": "franka", "host": "127.0.0.1", "mount": MOUNT,
                                              "camera": {"type": "fake_camera"}}}))
    assert main(["robot", "check", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "connection_lost" in err[0] and "127.0.0.1" in err[0]
