"""The realsense camera through librealsense's own software device: synthetic frames go through the plugin's real
SDK path (sensor profile, syncer, options, intrinsics), not a mock."""

from __future__ import annotations

import time

import numpy as np
import pytest

rs = pytest.importorskip("pyrealsense2")

from vgmvs_hardware.config import RealsenseConfig  # noqa: E402
from vgmvs_hardware.realsense import RealsenseCamera  # noqa: E402

H, W = 480, 640


class SoftCamera:
    """An ``rs.software_device`` whose one sensor offers colour (and depth), like a D405's stereo module."""

    def __init__(self, fps: int = 30, options: bool = True, depth: bool = False) -> None:
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.serial_number, "SOFT0001")
        self.device.register_info(rs.camera_info.name, "software D405")
        self.sensor = self.device.add_sensor("Stereo Module")
        self.intr = rs.intrinsics()
        self.intr.width, self.intr.height = W, H
        self.intr.fx, self.intr.fy, self.intr.ppx, self.intr.ppy = 431.5, 430.75, 318.25, 241.5
        self.intr.model = rs.distortion.brown_conrady
        self.intr.coeffs = [-0.052, 0.061, 0.0007, -0.0011, -0.019]
        if depth:  # pairs frames of both streams by timestamp, as a D400's own matcher does
            self.device.create_matcher(rs.matchers.default)
        self.color = self._stream(rs.stream.color, rs.format.rgb8, 3, uid=1, fps=fps)
        self.depth = self._stream(rs.stream.depth, rs.format.z16, 2, uid=0, fps=fps) if depth else None
        if depth:
            self.sensor.add_read_only_option(rs.option.depth_units, 0.0001)
            same = rs.extrinsics()
            same.rotation, same.translation = [1, 0, 0, 0, 1, 0, 0, 0, 1], [0, 0, 0]
            self.depth.register_extrinsics_to(self.color, same)
        if options:  # option_range(min, max, step, default): this binding stores its 3rd argument as default
            self.sensor.add_option(rs.option.enable_auto_exposure, rs.option_range(0, 1, 1, 1), True)
            self.sensor.add_option(rs.option.exposure, rs.option_range(1, 165000, 8500, 1), True)
            self.sensor.add_option(rs.option.gain, rs.option_range(16, 248, 16, 1), True)
            self.sensor.add_option(rs.option.enable_auto_white_balance, rs.option_range(0, 1, 1, 1), True)
            self.sensor.add_option(rs.option.white_balance, rs.option_range(2800, 6500, 4600, 10), True)
        self.number = 0

    def _stream(self, kind, fmt, bpp, uid, fps):
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid, vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = kind, 0, uid, W, H, fps, bpp, fmt
        vs.intrinsics = self.intr
        return self.sensor.add_video_stream(vs).as_video_stream_profile()

    def send(self, rgb: np.ndarray, timestamp_ms: float, domain, depth_raw: np.ndarray | None = None) -> None:
        self.number += 1
        for profile, pixels, bpp in ((self.depth, depth_raw, 2), (self.color, rgb, 3)):
            if profile is None:
                continue
            f = rs.software_video_frame()
            f.pixels, f.bpp, f.stride = np.ascontiguousarray(pixels), bpp, W * bpp
            f.timestamp, f.domain, f.frame_number, f.profile = timestamp_ms, domain, self.number, profile
            self.sensor.on_video_frame(f)


def _image(k: int) -> np.ndarray:
    rng = np.random.default_rng(k)
    return rng.integers(0, 256, (H, W, 3), dtype=np.uint8)


def _camera(soft: SoftCamera, clock=None, **options) -> RealsenseCamera:
    cam = RealsenseCamera(RealsenseConfig(settle_frames=0, **options), device=soft.device)
    if clock is not None:
        cam.bind_clock(clock)
    return cam


def test_frames_intrinsics_and_global_timestamps_arrive_as_sent():
    soft = SoftCamera()
    robot_t0 = time.monotonic() - 100.0
    cam = _camera(soft, clock=lambda: time.monotonic() - robot_t0)  # the robot's clock: 100 s ahead of monotonic
    cam.start()
    try:
        offset = cam._epoch_minus_clock
        assert abs(offset - (time.time() - (time.monotonic() - robot_t0))) < 0.05
        sent_ms = time.time() * 1000.0 - 4.0
        for k in range(3):
            rgb = _image(k)
            soft.send(rgb, sent_ms + k * 1000.0 / 30, rs.timestamp_domain.global_time)
            frame = cam.capture()
            np.testing.assert_array_equal(frame.rgb, rgb)
            assert frame.rgb.dtype == np.uint8 and frame.hw == (H, W)
            # global time is the host's epoch clock: mapped with the offset measured at start, nothing else
            assert frame.timestamp == pytest.approx((sent_ms + k * 1000.0 / 30) / 1000.0 - offset, abs=1e-6)
        np.testing.assert_allclose(frame.K, [[431.5, 0, 318.25], [0, 430.75, 241.5], [0, 0, 1]])
        np.testing.assert_allclose(frame.dist, [-0.052, 0.061, 0.0007, -0.0011, -0.019], rtol=1e-6)
        assert frame.depth is None
        assert cam.info["serial"] == "SOFT0001" and cam.info["distortion_model"] == "brown_conrady"
    finally:
        cam.close()


def test_hardware_clock_timestamps_keep_their_spacing_on_the_robot_clock():
    soft = SoftCamera(fps=90, options=False)
    now = [50.0]
    cam = _camera(soft, clock=lambda: now[0], fps=90)
    cam.start()
    try:
        stamps = []
        for k in range(4):
            now[0] = 50.0 + k / 90 + 0.002  # arrival 2 ms after exposure on the robot's clock
            soft.send(_image(k), 123456.0 + k * 1000.0 / 90, rs.timestamp_domain.hardware_clock)
            stamps.append(cam.capture().timestamp)
        assert stamps[0] == pytest.approx(50.002, abs=1e-9)  # the first frame fixes the offset ...
        np.testing.assert_allclose(np.diff(stamps), 1 / 90, atol=1e-9)  # ... the device's spacing is kept
    finally:
        cam.close()


def test_exposure_and_white_balance_are_locked_at_start():
    soft = SoftCamera()
    soft.sensor.set_option(rs.option.exposure, 12000.0)  # where auto exposure "settled"
    soft.sensor.set_option(rs.option.white_balance, 5100.0)
    cam = _camera(soft)
    cam.start()
    try:
        s = soft.sensor
        assert s.get_option(rs.option.enable_auto_exposure) == 0.0
        assert s.get_option(rs.option.enable_auto_white_balance) == 0.0
        assert s.get_option(rs.option.exposure) == 12000.0 and s.get_option(rs.option.white_balance) == 5100.0
        assert cam.info["locked"]["exposure"] == 12000.0
    finally:
        cam.close()
    soft = SoftCamera()
    cam = _camera(soft, exposure_us=3000.0, lock_exposure=False)  # a fixed exposure from YAML; WB left on auto
    cam.start()
    try:
        assert soft.sensor.get_option(rs.option.exposure) == 3000.0
        assert soft.sensor.get_option(rs.option.enable_auto_exposure) == 0.0
        assert soft.sensor.get_option(rs.option.enable_auto_white_balance) == 1.0
    finally:
        cam.close()


def test_aligned_depth_arrives_in_metres():
    soft = SoftCamera(options=False, depth=True)
    cam = _camera(soft, depth=True)
    cam.start()
    try:
        raw = np.full((H, W), 2500, np.uint16)  # 2500 depth units of 0.1 mm
        raw[:, : W // 2] = 4000
        # hardware-clock stamps from 0 at the stream's period: this syncer pairs the two streams from the second
        # frame on (its matcher learns the streams on the first)
        for k in range(2):
            soft.send(_image(k), k * 1000.0 / 30, rs.timestamp_domain.hardware_clock, depth_raw=raw)
        frame = cam.capture()
        np.testing.assert_array_equal(frame.rgb, _image(1))
        assert frame.depth is not None and frame.depth.shape == (H, W) and frame.depth.dtype == np.float32
        # identity extrinsics, equal intrinsics: each depth lands on its own pixel, in metres; rs.align leaves 0
        # (no depth) where its rounding drops a pixel, some 6 % of them here
        for cols, metres in ((slice(10, W // 2 - 10), 0.4), (slice(W // 2 + 10, W - 10), 0.25)):
            region = frame.depth[:, cols]
            assert np.mean(region > 0) > 0.9
            np.testing.assert_allclose(region[region > 0], metres, rtol=1e-6)
    finally:
        cam.close()


def test_a_mode_the_camera_does_not_offer_is_one_line():
    from vgmvs.config import ConfigError

    soft = SoftCamera(fps=30)
    cam = _camera(soft, fps=60)
    with pytest.raises(ConfigError, match=r"offers no .*480x640 at 60 Hz.*it offers: 480x640@30"):
        cam.start()


def test_no_frame_is_a_camera_error():
    from vgmvs.types import RobotError

    soft = SoftCamera()
    cam = _camera(soft, timeout_ms=50)
    cam.start()
    try:
        with pytest.raises(RobotError) as err:
            cam.capture()
        assert err.value.reason == "camera"
    finally:
        cam.close()
