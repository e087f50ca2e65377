"""``realsense``: an Intel RealSense colour stream (D405 in the paper) as a vgmvs Camera, through pyrealsense2.

The path is the SDK's sensor API, the same for a USB camera and for librealsense's software device (the tests):
the sensor that offers the colour mode is opened on that profile (with a depth profile when ``depth`` is on)
and started into a ``syncer`` that keeps only the newest frameset; ``capture`` waits for it.

- Intrinsics and distortion come from the colour stream profile (``Frame.K``, ``Frame.dist``).
- Timestamps: a ``global_time`` / ``system_time`` stamp is milliseconds on the host's epoch clock, mapped to the
  robot's clock with the offset between the two measured once at ``start``; a ``hardware_clock`` stamp (no
  global time) gets the offset of its first frame (that frame's transport latency, a few ms, stays in it).
- Exposure and white balance: auto for ``settle_frames`` frames, then the values reached are written back with
  auto off, so brightness and tint stay as they were when the reference was taken (or fixed values from YAML).
- ``depth: true`` aligns depth to the colour image (``rs.align``) and scales it to metres (``depth_units``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from vgmvs.config import ConfigError
from vgmvs.interfaces import Camera
from vgmvs.types import Frame, RobotError
from vgmvs_hardware.config import REALSENSE, RealsenseConfig


def _rs() -> Any:
    try:
        import pyrealsense2 as rs
    except ImportError as exc:  # e.g. libusb-1.0 missing: the README's Install section
        raise ConfigError(f"camera type 'realsense': pyrealsense2 does not import ({exc}); install it with "
                          f"{REALSENSE.pip} (on Debian/Ubuntu also: apt-get install libusb-1.0-0)") from None
    return rs


def find_device(rs: Any, serial: str | None) -> Any:
    """The connected RealSense with this serial number (the only one when ``serial`` is None)."""
    devices = list(rs.context().query_devices())
    if not devices:
        raise RobotError("no RealSense camera is connected (check the USB 3 cable; `rs-enumerate-devices` lists "
                         "what librealsense sees)", reason="camera")
    serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
    if serial is None:
        if len(devices) > 1:
            raise ConfigError(f"robot.camera.serial: {len(devices)} RealSense cameras are connected "
                              f"({', '.join(serials)}); set the serial of the wrist camera")
        return devices[0]
    if serial not in serials:
        raise ConfigError(f"robot.camera.serial: no connected RealSense has serial {serial!r}; connected: "
                          f"{', '.join(serials)}")
    return devices[serials.index(serial)]


def _find_profile(rs: Any, device: Any, stream: Any, fmt: Any, hw: tuple[int, int] | None, fps: int
                  ) -> tuple[int, Any, Any]:
    """(sensor index, sensor, video stream profile) for the stream / format / size / rate; ConfigError listing
    what exists. The index identifies the sensor: each query returns new wrappers of the same one."""
    offered = []
    for index, sensor in enumerate(device.query_sensors()):
        for profile in sensor.get_stream_profiles():
            if profile.stream_type() != stream or not profile.is_video_stream_profile():
                continue
            video = profile.as_video_stream_profile()
            offered.append(f"{video.height()}x{video.width()}@{profile.fps()} {profile.format()}")
            size_ok = hw is None or (video.height(), video.width()) == tuple(hw)
            if size_ok and profile.format() == fmt and profile.fps() == fps:
                return index, sensor, video
    want = f"{hw[0]}x{hw[1]}" if hw else "any size"
    raise ConfigError(f"robot.camera: the camera offers no {stream} stream {want} at {fps} Hz in {fmt}; it offers: "
                      f"{', '.join(sorted(set(offered))) or '(none)'}")


def intrinsics_to_K_dist(intr: Any, rs: Any) -> tuple[np.ndarray, np.ndarray | None, str]:
    """(K, OpenCV distortion or None, model name) of a pyrealsense2 ``intrinsics``.

    Brown-Conrady coefficients are OpenCV's (k1, k2, p1, p2, k3); an inverse (undistorting) or fisheye model has
    no OpenCV equivalent here, so dist is None and the model name says why.
    """
    K = np.array([[intr.fx, 0.0, intr.ppx], [0.0, intr.fy, intr.ppy], [0.0, 0.0, 1.0]], dtype=np.float64)
    model = str(intr.model).split(".")[-1]
    if intr.model == rs.distortion.none:
        return K, np.zeros(5), model
    if intr.model in (rs.distortion.brown_conrady, rs.distortion.modified_brown_conrady):
        return K, np.asarray(intr.coeffs, dtype=np.float64), model
    return K, None, model


class RealsenseCamera(Camera):
    """See the module docstring. ``device`` (tests: an ``rs.software_device``) skips the search by serial."""

    name = "realsense"
    extra = REALSENSE

    def __init__(self, config: RealsenseConfig, *, device: Any = None) -> None:
        self.config = config
        self._device = device
        self._clock: Callable[[], float] = time.monotonic
        self._syncer = None
        self._sensors: list[Any] = []
        self._align = None
        self._depth_scale = 1.0
        self._epoch_minus_clock = 0.0  # host epoch seconds - robot clock, measured at start
        self._hw_offset: float | None = None  # robot clock - hardware-clock seconds, from the first frame
        self.K = np.eye(3)
        self.dist: np.ndarray | None = None
        self.info: dict[str, Any] = {}  # what `vgmvs robot check` prints: device, mode, intrinsics, locks

    def bind_clock(self, clock: Callable[[], float]) -> None:
        self._clock = clock

    # ----- start -----
    def start(self) -> None:
        rs = _rs()
        cfg = self.config
        device = self._device if self._device is not None else find_device(rs, cfg.serial)
        i_color, color_sensor, color = _find_profile(rs, device, rs.stream.color, rs.format.rgb8, cfg.image_hw,
                                                     cfg.fps)
        groups: dict[int, tuple[Any, list[Any]]] = {i_color: (color_sensor, [color])}
        if cfg.depth:  # on a D405 depth and colour come from the same (stereo) sensor: one open for both
            i_depth, depth_sensor, depth = _find_profile(rs, device, rs.stream.depth, rs.format.z16, None, cfg.fps)
            groups.setdefault(i_depth, (depth_sensor, []))[1].append(depth)
            self._depth_scale = float(depth_sensor.get_option(rs.option.depth_units))
            self._align = rs.align(rs.stream.color)
        self._syncer = rs.syncer(1)  # keeps the newest frameset only: capture never returns a stale image
        for sensor, profiles in groups.values():
            sensor.open(profiles if len(profiles) > 1 else profiles[0])
            sensor.start(self._syncer)
            self._sensors.append(sensor)
        self.K, self.dist, model = intrinsics_to_K_dist(color.get_intrinsics(), rs)
        self._epoch_minus_clock = time.time() - self._clock()
        self.info = {"device": _info(rs, device, "name"), "serial": _info(rs, device, "serial_number"),
                     "firmware": _info(rs, device, "firmware_version"),
                     "usb": _info(rs, device, "usb_type_descriptor"),
                     "mode": f"{cfg.image_hw[0]}x{cfg.image_hw[1]}@{cfg.fps} rgb8" + (" + aligned depth" * cfg.depth),
                     "distortion_model": model}
        self.info["locked"] = self._lock(rs, color_sensor)

    def _lock(self, rs: Any, sensor: Any) -> dict[str, float]:
        """Fix exposure / gain / white balance (the values written, by option name)."""
        cfg = self.config
        fixed = {rs.option.exposure: cfg.exposure_us, rs.option.gain: cfg.gain,
                 rs.option.white_balance: cfg.white_balance_k}
        auto = {rs.option.exposure: rs.option.enable_auto_exposure, rs.option.gain: rs.option.enable_auto_exposure,
                rs.option.white_balance: rs.option.enable_auto_white_balance}
        wanted = [o for o, v in fixed.items() if v is not None or cfg.lock_exposure]
        wanted = [o for o in wanted if sensor.supports(o) and sensor.supports(auto[o])]
        if any(fixed[o] is None for o in wanted):
            for _ in range(cfg.settle_frames):  # let auto exposure / white balance settle on the scene
                self._wait()
        values = {o: float(fixed[o]) if fixed[o] is not None else float(sensor.get_option(o)) for o in wanted}
        for o in wanted:
            sensor.set_option(auto[o], 0.0)
        for o, v in values.items():
            sensor.set_option(o, v)
        return {o.name: v for o, v in values.items()}

    # ----- frames -----
    def _wait(self) -> Any:
        if self._syncer is None:
            raise RuntimeError("RealsenseCamera.capture() before start()")
        try:
            return self._syncer.wait_for_frames(self.config.timeout_ms)
        except RuntimeError as exc:  # pyrealsense2 raises RuntimeError("Frame didn't arrive within ...")
            raise RobotError(f"no frame from the RealSense within {self.config.timeout_ms} ms ({exc})",
                             reason="camera") from None

    def robot_time(self, timestamp_ms: float, domain: Any) -> float:
        """A frame's timestamp (ms, in its domain) on the robot's clock (seconds)."""
        rs = _rs()
        if domain in (rs.timestamp_domain.global_time, rs.timestamp_domain.system_time):
            return timestamp_ms / 1000.0 - self._epoch_minus_clock
        if self._hw_offset is None:
            self._hw_offset = self._clock() - timestamp_ms / 1000.0
        return timestamp_ms / 1000.0 + self._hw_offset

    def capture(self) -> Frame:
        frames = self._wait()
        if self._align is not None:
            for _ in range(3):  # the syncer lets out unpaired frames until it has seen both streams
                if frames.get_depth_frame() and frames.get_color_frame():
                    break
                frames = self._wait()
            frames = self._align.process(frames)
        color = frames.get_color_frame()
        if not color:
            raise RobotError("the RealSense frameset has no colour frame", reason="camera")
        rgb = np.asanyarray(color.get_data()).copy()
        timestamp = self.robot_time(color.get_timestamp(), color.get_frame_timestamp_domain())
        depth = None
        if self._align is not None:
            d = frames.get_depth_frame()
            if not d:
                raise RobotError("the RealSense frameset has no depth frame (depth: true)", reason="camera")
            depth = np.asanyarray(d.get_data()).astype(np.float32) * np.float32(self._depth_scale)
        return Frame(rgb=rgb, K=self.K.copy(), timestamp=timestamp, depth=depth,
                     dist=None if self.dist is None else self.dist.copy())

    def close(self) -> None:
        for sensor in self._sensors:
            try:
                sensor.stop()
                sensor.close()
            except RuntimeError:  # already stopped (a device unplugged mid-run)
                pass
        self._sensors = []
        self._syncer = None


def _info(rs: Any, device: Any, key: str) -> str | None:
    what = getattr(rs.camera_info, key)
    return device.get_info(what) if device.supports(what) else None
