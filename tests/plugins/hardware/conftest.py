"""Fixtures of the hardware-plugin tests: a simulated clock, the fake vendor connections, a fake camera."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from fakes import FakeCamera, FakeCameraConfig, SimClock  # noqa: E402


@pytest.fixture
def clock(monkeypatch):
    from vgmvs_hardware import arm

    sim = SimClock()
    monkeypatch.setattr(arm, "CLOCK", sim)
    return sim


@pytest.fixture
def hw_registry(registry):
    """The first-party registry plus the fake camera (``robot.camera: {type: fake_camera}``)."""
    registry.add_camera("fake_camera", FakeCamera, FakeCameraConfig)
    return registry


@pytest.fixture
def fake_franky(monkeypatch, clock):
    franky = pytest.importorskip("franky")
    from fakes import FakeFrankyRobot

    monkeypatch.setattr(FakeFrankyRobot, "clock", clock, raising=False)
    monkeypatch.setattr(franky, "Robot", FakeFrankyRobot)
    return FakeFrankyRobot


@pytest.fixture
def ur_box(monkeypatch, clock):
    rtde_control = pytest.importorskip("rtde_control")
    import dashboard_client
    import rtde_receive
    from fakes import FakeDashboardClient, FakeRTDEControl, FakeRTDEReceive, URController

    box = URController(clock)
    for cls in (FakeRTDEControl, FakeRTDEReceive, FakeDashboardClient):
        monkeypatch.setattr(cls, "box", box, raising=False)
    monkeypatch.setattr(rtde_control, "RTDEControlInterface", FakeRTDEControl)
    monkeypatch.setattr(rtde_receive, "RTDEReceiveInterface", FakeRTDEReceive)
    monkeypatch.setattr(dashboard_client, "DashboardClient", FakeDashboardClient)
    return box
