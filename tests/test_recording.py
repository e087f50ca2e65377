"""Rerun recordings: what a servo run writes, read back with rerun's own reader (vgmvs.recording)."""

from __future__ import annotations

import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vgmvs import se3
from vgmvs.config import load_run_config
from vgmvs.recording import (
    RerunRecorder,
    RunPaths,
    close_stream,
    live_url,
    log_camera,
    log_path,
    log_scalars,
    log_text,
    open_stream,
    read_recording,
    set_time,
)
from vgmvs.runner import build_components, make_observers, run_trial
from vgmvs.types import Frame, PointFeatures, StepRecord

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "kinematic_oracle.yaml"


def _run(tmp_path: Path, *overrides: str, name: str = "run.rrd"):
    path = tmp_path / name
    cfg = load_run_config(CONFIG, [f"record.rerun={path}", "record.plot=false", *overrides])
    parts = build_components(cfg)
    try:
        result = run_trial(cfg, parts, make_observers(cfg, run_name="test", T_e_c=parts.robot.T_e_c))
    finally:
        parts.close()
    return cfg, result, path


def _temporal(rows):
    return [r for r in rows if not r["static"] and r["step"] is not None]


def _values(rows, column):
    return {r["step"]: r[column] for r in _temporal(rows) if r.get(column) is not None}


@pytest.fixture(scope="module")
def kinematic_run(tmp_path_factory):
    cfg, result, path = _run(tmp_path_factory.mktemp("rec"))
    return cfg, result, path, read_recording(path)


def test_servo_run_has_every_entity(kinematic_run):
    """A converged oracle run records every documented entity path (with the leading '/' rerun adds)."""
    _, result, _, data = kinematic_run
    assert result.converged
    expected = [RunPaths.WORLD, RunPaths.TCP, RunPaths.TCP_PATH, RunPaths.CAMERA, RunPaths.IMAGE,
                RunPaths.REFERENCE_CAMERA, RunPaths.REFERENCE_IMAGE, RunPaths.TARGET_TCP,
                RunPaths.PREDICTED_TARGET_TCP, RunPaths.COMMANDED_TCP, RunPaths.INCREMENT_T_MM,
                RunPaths.INCREMENT_R_DEG, RunPaths.INCREMENT_T_XYZ_MM, RunPaths.INCREMENT_ROTVEC_DEG,
                RunPaths.ERROR_T_MM, RunPaths.ERROR_R_DEG, RunPaths.SPEED_LINEAR, RunPaths.SPEED_ANGULAR,
                RunPaths.ESTIMATE_MS, RunPaths.TICK_MS, RunPaths.EVENTS]
    missing = [p for p in expected if "/" + p not in data]
    assert not missing, f"missing entities {missing}; recorded {sorted(data)}"
    assert data["/world"][0]["ViewCoordinates:xyz"] is not None and data["/world"][0]["static"]
    # reference image, reference camera and target are static; the image is a JPEG with a pinhole
    ref_rows = data["/" + RunPaths.REFERENCE_IMAGE]
    assert all(r["static"] for r in ref_rows)
    assert any(r.get("EncodedImage:media_type") == ["image/jpeg"] for r in ref_rows)
    assert any(r.get("Pinhole:image_from_camera") is not None for r in ref_rows)
    assert all(r["static"] for r in data["/" + RunPaths.TARGET_TCP])


def test_steps_and_increments_equal_step_records(kinematic_run):
    """One logged step per StepRecord, on the step and sim_time timelines; the scalars are the records' values."""
    cfg, result, _, data = kinematic_run
    steps = result.steps
    tcp = _temporal(data["/" + RunPaths.TCP])
    assert [r["step"] for r in tcp] == [s.k for s in steps]
    assert [r["sim_time"] for r in tcp] == pytest.approx([s.t_sim for s in steps], abs=1e-9)
    t_mm = _values(data["/" + RunPaths.INCREMENT_T_MM], "Scalars:scalars")
    R_deg = _values(data["/" + RunPaths.INCREMENT_R_DEG], "Scalars:scalars")
    ok = [s for s in steps if s.ok]
    assert sorted(t_mm) == [s.k for s in ok]
    for s in ok:
        assert t_mm[s.k][0] == pytest.approx(s.increment_t_mm, rel=1e-12)
        assert R_deg[s.k][0] == pytest.approx(s.increment_R_deg, rel=1e-12)
    xyz = _values(data["/" + RunPaths.INCREMENT_T_XYZ_MM], "Scalars:scalars")
    for s in ok:
        np.testing.assert_allclose(xyz[s.k], s.T_e_e0[:3, 3] * 1000.0, rtol=1e-12)
    e_t = _values(data["/" + RunPaths.ERROR_T_MM], "Scalars:scalars")
    e_R = _values(data["/" + RunPaths.ERROR_R_DEG], "Scalars:scalars")
    for s in steps:
        assert e_t[s.k][0] == pytest.approx(s.e_t_mm, rel=1e-12)
        assert e_R[s.k][0] == pytest.approx(s.e_R_deg, rel=1e-12)
    # the big first step of a "large" perturbation gets clamped: the speed is the commanded one, not predicted
    lin = _values(data["/" + RunPaths.SPEED_LINEAR], "Scalars:scalars")
    ang = _values(data["/" + RunPaths.SPEED_ANGULAR], "Scalars:scalars")
    commanded = [s for s in steps if s.T_e_e0_cmd is not None]
    assert sorted(lin) == [s.k for s in commanded]
    for s in commanded:
        assert lin[s.k][0] == pytest.approx(se3.translation_norm(s.T_e_e0_cmd) * 1000.0 * cfg.loop.rate_hz)
        assert ang[s.k][0] == pytest.approx(math.degrees(se3.angle(s.T_e_e0_cmd)) * cfg.loop.rate_hz)
    assert max(v[0] for v in lin.values()) == pytest.approx(cfg.loop.max_step_t_mm * cfg.loop.rate_hz, rel=1e-9)


def test_poses_match_records(kinematic_run):
    """TCP, camera (Frame.T_w_c) and commanded poses are logged as Transform3D equal to the run's (float32)."""
    _, result, _, data = kinematic_run
    tcp = {r["step"]: r for r in _temporal(data["/" + RunPaths.TCP])}
    cam = {r["step"]: r for r in _temporal(data["/" + RunPaths.CAMERA])}
    cmd = {r["step"]: r for r in _temporal(data["/" + RunPaths.COMMANDED_TCP])}
    T_e_c_true = np.eye(4)
    T_e_c_true[:3, 3] = (0.0, 0.05, 0.0)  # kinematic robot's default mount, no mount error
    for s in result.steps:
        for row, T in ((tcp[s.k], s.T_w_e), (cam[s.k], s.T_w_e @ T_e_c_true)):
            p, q = se3.to_pos_quat_xyzw(T)
            np.testing.assert_allclose(row["Transform3D:translation"][0], p, atol=1e-6)
            q_log = np.array(row["Transform3D:quaternion"][0])
            assert abs(abs(float(np.dot(q_log, q))) - 1.0) < 1e-6
        if s.T_w_e_cmd is not None:
            np.testing.assert_allclose(cmd[s.k]["Transform3D:translation"][0], s.T_w_e_cmd[:3, 3], atol=1e-6)
    images = _temporal(data["/" + RunPaths.IMAGE])
    assert len([r for r in images if r.get("EncodedImage:blob") is not None]) == len(result.steps)
    path_rows = data["/" + RunPaths.TCP_PATH]
    strip = np.array(path_rows[0]["LineStrips3D:strips"][0])
    np.testing.assert_allclose(strip, np.array([s.T_w_e[:3, 3] for s in result.steps]), atol=1e-6)


def test_events_and_size(kinematic_run):
    """The end of the run is a text log; a 20-step run with 48x64 images stays well under 0.5 MB."""
    _, result, path, data = kinematic_run
    texts = [r["TextLog:text"][0] for r in data["/" + RunPaths.EVENTS] if r.get("TextLog:text")]
    assert any(t.startswith(f"converged after {result.iterations} iterations") for t in texts), texts
    assert path.stat().st_size < 500_000


def test_failures_are_text_logs_and_skip_increments(tmp_path):
    """Steps without an estimate log a WARN with the reason and no increment; a timeout ends as ERROR."""
    _, result, path = _run(tmp_path, "estimator.failure_rate=0.4", "estimator.seed=3",
                           "loop.max_consecutive_failures=100", "loop.timeout_s=0.5")
    data = read_recording(path)
    failed = [s for s in result.steps if not s.ok]
    assert failed, "the seed should give some failed steps"
    events = [r for r in data["/" + RunPaths.EVENTS] if r.get("TextLog:text")]
    warns = {r["step"]: r["TextLog:text"][0] for r in events if r["TextLog:level"] == ["WARN"]}
    assert sorted(warns) == [s.k for s in failed]
    assert all("simulated_failure" in t for t in warns.values())
    t_mm = _values(data["/" + RunPaths.INCREMENT_T_MM], "Scalars:scalars")
    assert sorted(t_mm) == [s.k for s in result.steps if s.ok]
    assert len(_temporal(data["/" + RunPaths.TCP])) == len(result.steps)
    if not result.converged:
        assert any(r["TextLog:level"] == ["ERROR"] and result.reason in r["TextLog:text"][0] for r in events)


def test_image_every_thins_current_images(tmp_path):
    """image_every=5 keeps steps 0, 5, 10, ... of the current image, every other entity still per step."""
    path = tmp_path / "thin.rrd"
    cfg = load_run_config(CONFIG, ["record.plot=false"])
    parts = build_components(cfg)
    rec = RerunRecorder(open_stream("test", path=path), image_every=5, dt=1 / cfg.loop.rate_hz)
    result = run_trial(cfg, parts, [rec])
    data = read_recording(path)
    blobs = [r["step"] for r in _temporal(data["/" + RunPaths.IMAGE]) if r.get("EncodedImage:blob")]
    assert blobs == [s.k for s in result.steps if s.k % 5 == 0]
    assert len(_temporal(data["/" + RunPaths.TCP])) == len(result.steps)


def _features_step(rec: RerunRecorder, K: np.ndarray, with_pixels: bool) -> np.ndarray:
    s = np.array([[0.1, -0.05], [-0.2, 0.15], [0.0, 0.0]])
    s_star = s * 0.9
    uv = np.stack([K[0, 0] * s[:, 0] + K[0, 2], K[1, 1] * s[:, 1] + K[1, 2]], axis=1)
    est = PointFeatures(s=s, s_star=s_star, uv=uv if with_pixels else None)
    T = np.eye(4)
    frame = Frame(rgb=np.zeros((48, 64, 3), np.uint8), K=K, timestamp=0.0, T_w_e=T)
    rec.on_reference(frame, T)
    inc = se3.make(t=np.array([0.001, 0.0, 0.0]))
    record = StepRecord(k=0, t_sim=0.0, T_w_e=T, ok=True, T_e_e0=inc, T_e_e0_cmd=inc, T_w_e_cmd=inc, n_features=3)
    rec.on_step(record, frame, est)
    rec.close()
    return uv


@pytest.mark.parametrize("with_pixels", [True, False])
def test_ibvs_features_are_points_on_the_images(tmp_path, with_pixels):
    """PointFeatures become Points2D on the current image (uv) and on the reference (uv_star), in pixels;
    without uv they are computed from the normalized points and K. Without T_w_c the camera is T_w_e @ T_e_c."""
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    path = tmp_path / "feat.rrd"
    T_e_c = se3.make(t=np.array([0.0, 0.05, 0.0]))
    uv = _features_step(RerunRecorder(open_stream("test", path=path), T_e_c=T_e_c, dt=0.1), K, with_pixels)
    data = read_recording(path)
    cur = _temporal(data["/" + RunPaths.FEATURES])[0]["Points2D:positions"]
    np.testing.assert_allclose(np.array(cur), uv, atol=1e-4)
    ref = np.array(_temporal(data["/" + RunPaths.REFERENCE_FEATURES])[0]["Points2D:positions"])
    s_star = np.array([[0.1, -0.05], [-0.2, 0.15], [0.0, 0.0]]) * 0.9
    np.testing.assert_allclose(ref, s_star * 60.0 + [31.5, 23.5], atol=1e-4)
    assert "/" + RunPaths.FEATURE_ERRORS in data
    assert _values(data["/" + RunPaths.N_FEATURES], "Scalars:scalars") == {0: [3.0]}
    assert _values(data["/" + RunPaths.SPEED_LINEAR], "Scalars:scalars") == {0: [pytest.approx(10.0)]}
    cam = _temporal(data["/" + RunPaths.CAMERA])[0]
    np.testing.assert_allclose(cam["Transform3D:translation"][0], [0.0, 0.05, 0.0], atol=1e-7)


def test_two_recordings_coexist(tmp_path):
    """Two streams open at once (the bench: one trial per method) write two separate, complete files."""
    a, b = tmp_path / "a.rrd", tmp_path / "b.rrd"
    rec_a, rec_b = open_stream("bench", path=a), open_stream("bench", path=b)
    for i in range(4):
        set_time(rec_a, step=i)
        set_time(rec_b, reset=True, step=i, epoch=i // 2, sim_time=0.5 * i)
        log_scalars(rec_a, "train", {"loss": 1.0 / (i + 1)})
        log_scalars(rec_b, "val", {"e_t_mm": 10.0 * i, "skipped": None})
    log_text(rec_b, "events", "done", level="warn")
    close_stream(rec_a)
    close_stream(rec_b)
    da, db = read_recording(a), read_recording(b)
    assert "/train/loss" in da and "/val/e_t_mm" not in da
    assert "/val/e_t_mm" in db and "/train/loss" not in db and "/val/skipped" not in db
    assert _values(da["/train/loss"], "Scalars:scalars") == {i: [1.0 / (i + 1)] for i in range(4)}
    rows = _temporal(db["/val/e_t_mm"])
    assert [r["epoch"] for r in rows] == [0, 0, 1, 1]
    assert [r["sim_time"] for r in rows] == pytest.approx([0.0, 0.5, 1.0, 1.5])
    assert db["/events"][0]["TextLog:level"] == ["WARN"]
    with pytest.raises(TypeError, match="bool"):
        set_time(rec_a, step=True)


def test_collection_helpers(tmp_path):
    """log_camera / log_path (the collection's pose stream and spiral) read back with their poses."""
    path = tmp_path / "c.rrd"
    rec = open_stream("collect", path=path)
    K = np.array([[50.0, 0, 15.5], [0, 50.0, 11.5], [0, 0, 1]])
    poses = [se3.make(se3.rotvec_to_matrix([0, 0, 0.1 * i]), [0.01 * i, 0, 0.3]) for i in range(5)]
    for i, T in enumerate(poses):
        set_time(rec, sample=i)
        log_camera(rec, "world/camera", T, K, np.full((24, 32, 3), 40 * i, np.uint8))
    log_path(rec, "world/spiral", poses)
    close_stream(rec)
    data = read_recording(path)
    rows = [r for r in data["/world/camera"] if not r["static"]]
    assert [r["sample"] for r in rows] == list(range(5))
    np.testing.assert_allclose(rows[3]["Transform3D:translation"][0], [0.03, 0, 0.3], atol=1e-7)
    assert len([r for r in data["/world/camera/image"] if r.get("EncodedImage:blob")]) == 5
    np.testing.assert_allclose(data["/world/spiral"][0]["LineStrips3D:strips"][0],
                               [T[:3, 3] for T in poses], atol=1e-7)
    with pytest.raises(ValueError, match="expected"):
        log_path(open_stream("x"), "p", np.zeros((3, 2)))


def test_live_url_parsing():
    """rerun_live: True is rerun's default viewer, "host:port" and full URLs are accepted; junk is refused."""
    assert live_url(True) == "rerun+http://127.0.0.1:9876/proxy"
    assert live_url("10.0.0.2:9000") == "rerun+http://10.0.0.2:9000/proxy"
    assert live_url(":9001") == "rerun+http://127.0.0.1:9001/proxy"
    assert live_url("rerun+http://h:1/proxy") == "rerun+http://h:1/proxy"
    assert live_url(False) is None and live_url(None) is None
    with pytest.raises(ValueError, match="host:port"):
        live_url("host:abc")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_live_without_viewer_warns_and_writes_the_file(tmp_path):
    """No viewer at the live address: a warning, no hang, and the file recording is complete."""
    port = _free_port()
    start = time.perf_counter()
    with pytest.warns(RuntimeWarning, match="no rerun viewer"):
        _, result, path = _run(tmp_path, f"record.rerun_live='127.0.0.1:{port}'")
    assert time.perf_counter() - start < 10
    assert len(_temporal(read_recording(path)["/" + RunPaths.TCP])) == len(result.steps)


@pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun CLI (viewer) is not installed")
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_live_and_file_together(tmp_path):
    """With a viewer listening (`rerun --port P --save`), the run streams to it and writes the file too."""
    port = _free_port()
    live = tmp_path / "live.rrd"
    # its own process group: the `rerun` entry point is a wrapper that starts the viewer binary as a child,
    # which a terminate() of the wrapper alone would leave running
    server = subprocess.Popen(["rerun", "--port", str(port), "--save", str(live)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 20
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        else:
            pytest.fail("rerun viewer did not start listening")
        _, result, path = _run(tmp_path, f"record.rerun_live='127.0.0.1:{port}'")
        n = len(result.steps)
        assert len(_temporal(read_recording(path)["/" + RunPaths.TCP])) == n
        deadline = time.time() + 10
        got = 0
        while time.time() < deadline and got < n:
            time.sleep(0.2)
            if live.exists():
                try:
                    got = len(_temporal(read_recording(live).get("/" + RunPaths.TCP, [])))
                except Exception:  # noqa: BLE001 - file still being written
                    got = 0
        assert got == n
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
        left = _live_group_members(server.pid, wait_s=5.0)
        for pid in left:  # leave nothing behind for the next test or the next suite, then fail
            os.kill(pid, signal.SIGKILL)
    assert not left, f"rerun viewer processes outlived the test: {left}"


def _live_group_members(pgid: int, wait_s: float) -> list[int]:
    """Processes (not zombies) still in process group ``pgid`` after up to ``wait_s`` seconds (Linux /proc)."""
    deadline = time.time() + wait_s
    while True:
        left = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()  # after "pid (comm)": state ppid pgrp ...
            except OSError:
                continue  # ended while we looked
            if int(fields[2]) == pgid and fields[0] != "Z":
                left.append(int(stat.parent.name))
        if not left or time.time() > deadline:
            return left
        time.sleep(0.1)


def test_no_rerun_import_when_recording_is_off():
    """`import vgmvs.runner` / `vgmvs.recording` and a run without recording leave rerun unimported."""
    code = (
        "import sys, vgmvs.runner, vgmvs.recording\n"
        "from vgmvs.config import load_run_config\n"
        "from vgmvs.runner import build_components, make_observers, run_trial\n"
        f"cfg = load_run_config({str(CONFIG)!r}, ['record.plot=false'])\n"
        "parts = build_components(cfg)\n"
        "obs = make_observers(cfg)\n"
        "assert obs == []\n"
        "r = run_trial(cfg, parts, obs)\n"
        "assert r.converged\n"
        "print(sorted(m for m in sys.modules if m == 'rerun' or m.startswith(('rerun.', 'rerun_bindings'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_from_config_needs_a_sink():
    """A record section with neither rerun nor rerun_live is refused with the fix in the message."""
    cfg = load_run_config(CONFIG)
    with pytest.raises(ValueError, match="record.rerun"):
        RerunRecorder.from_config(cfg.record)


def test_cli_run_writes_a_recording(tmp_path):
    """`vgmvs run <config> --rerun out.rrd` writes a recording with one step per row of steps.csv."""
    from vgmvs.cli import main

    rrd = tmp_path / "out.rrd"
    assert main(["run", str(CONFIG), "--rerun", str(rrd), "--out", str(tmp_path / "out"),
                 "--set", "record.plot=false"]) == 0
    n_rows = len((tmp_path / "out" / "steps.csv").read_text().strip().splitlines()) - 1
    assert len(_temporal(read_recording(rrd)["/" + RunPaths.TCP])) == n_rows


@pytest.mark.skipif(shutil.which("rerun") is None, reason="the rerun CLI is not installed")
def test_rerun_cli_verifies_the_file(kinematic_run):
    """rerun's own `rerun rrd verify` loads and interprets the run's recording without error."""
    _, _, path, _ = kinematic_run
    out = subprocess.run(["rerun", "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "verified without error" in out.stdout + out.stderr


def test_orb_ibvs_run_records_matched_features(tmp_path):
    """ORB-IBVS on a rendered textured plane: every step's matched pixels (PointFeatures.uv / uv_star) are the
    Points2D on the current image, and the feature count series equals StepRecord.n_features."""
    pytest.importorskip("cv2")
    synthetic = pytest.importorskip("vgmvs_ibvs.synthetic")
    from vgmvs_ibvs.config import IbvsConfig, OrbIbvsConfig
    from vgmvs_ibvs.controller import IbvsController
    from vgmvs_ibvs.orb import OrbIbvsEstimator
    from vgmvs_reference import KinematicRobot, KinematicRobotConfig

    from vgmvs.config import LoopConfig
    from vgmvs.loop import result_from_records, servo

    camera = synthetic.PlaneCamera((120, 160), 150.0)

    class PlaneRobot(KinematicRobot):
        def capture(self) -> Frame:
            frame = camera.render(self.true_T_w_c(), timestamp=self.time())
            frame.T_w_e = self.ee_pose()
            return frame

    class Keep(OrbIbvsEstimator):
        def __init__(self, config):
            super().__init__(config)
            self.seen = []

        def estimate(self, frame):
            est = super().estimate(frame)
            self.seen.append(est)
            return est

    robot = PlaneRobot(KinematicRobotConfig())
    T_w_c0 = synthetic.looking_down(0.2)
    T_w_e0 = T_w_c0 @ se3.inv(robot.T_e_c)
    robot.reset(T_w_e0)
    reference = robot.capture()
    est = Keep(OrbIbvsConfig())
    est.set_reference(reference)
    robot.reset(T_w_c0 @ se3.make(se3.rotvec_to_matrix([0.0, 0.0, 0.05]), [0.008, -0.005, 0.01])
                @ se3.inv(robot.T_e_c))
    loop = LoopConfig(timeout_s=0.4)
    path = tmp_path / "ibvs.rrd"
    rec = RerunRecorder(open_stream("ibvs", path=path), dt=1 / loop.rate_hz)
    rec.on_reference(reference, T_w_e0)
    reason, records = servo(robot, est, IbvsController(IbvsConfig(gain=30.0), T_e_c=robot.T_e_c, dt=rec.dt), loop,
                            T_w_e0_true=T_w_e0, observers=[rec])
    rec.on_end(result_from_records(reason, records, T_w_e_final=robot.ee_pose(), T_w_e0=T_w_e0, success=None,
                                   wall_time_s=0.0, sim_time_s=0.0))
    data = read_recording(path)
    ok = [r for r in records if r.ok]
    assert len(ok) >= 3 and len(est.seen) == len(records)
    cur = {r["step"]: np.array(r["Points2D:positions"]) for r in _temporal(data["/" + RunPaths.FEATURES])}
    des = {r["step"]: np.array(r["Points2D:positions"]) for r in _temporal(data["/" + RunPaths.FEATURES_DESIRED])}
    assert sorted(cur) == [r.k for r in ok]
    for r, e in zip(records, est.seen):
        np.testing.assert_allclose(cur[r.k], e.uv, atol=1e-3)  # float32 in the file
        np.testing.assert_allclose(des[r.k], e.uv_star, atol=1e-3)
    counts = _values(data["/" + RunPaths.N_FEATURES], "Scalars:scalars")
    assert counts == {r.k: [float(r.n_features)] for r in ok}


def test_cli_rerun_live_flag(tmp_path):
    """`--rerun-live HOST:PORT` reaches record.rerun_live (quoted, so YAML does not read it as a number)."""
    from vgmvs.cli import main

    port = _free_port()
    rrd = tmp_path / "out.rrd"
    with pytest.warns(RuntimeWarning, match=f"127.0.0.1:{port}/proxy"):
        assert main(["run", str(CONFIG), "--rerun", str(rrd), "--rerun-live", f"127.0.0.1:{port}",
                     "--out", str(tmp_path / "out"), "--set", "record.plot=false"]) == 0
    assert rrd.stat().st_size > 0
