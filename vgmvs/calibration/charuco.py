"""The ChArUco board: OpenCV board object, printable image, a textured mesh for simulation, detection + pose.

Board frame ``b`` (OpenCV's): origin at the pattern's outer top-left corner, x along the columns, y along the
rows (down the printed image), z into the board. Corner k of the chessboard sits at
``board.getChessboardCorners()[k]`` (metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vgmvs import se3
from vgmvs.calibration.config import BoardConfig
from vgmvs.config import ConfigError


def make_board(spec: BoardConfig, source: str = "board"):
    """cv2.aruco.CharucoBoard for the spec; ConfigError for an unknown dictionary or too few markers."""
    import cv2

    code = getattr(cv2.aruco, spec.dictionary, None)
    if not spec.dictionary.startswith("DICT_") or not isinstance(code, int):
        known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))
        raise ConfigError(f"{source}.dictionary: {spec.dictionary!r} is not an OpenCV ArUco dictionary; "
                          f"use one of {', '.join(known[:6])}, ...")
    dictionary = cv2.aruco.getPredefinedDictionary(code)
    n_markers = (spec.squares[0] * spec.squares[1]) // 2
    if n_markers > dictionary.bytesList.shape[0]:
        raise ConfigError(f"{source}: a {spec.squares[0]}x{spec.squares[1]} board needs {n_markers} markers, "
                          f"{spec.dictionary} has {dictionary.bytesList.shape[0]}; choose a larger dictionary")
    board = cv2.aruco.CharucoBoard(tuple(spec.squares), spec.square_mm / 1000.0, spec.marker_mm / 1000.0,
                                   dictionary)
    board.setLegacyPattern(spec.legacy_pattern)
    return board


def pattern_size_m(spec: BoardConfig) -> tuple[float, float]:
    """(width, height) of the square pattern, without the margin (m)."""
    return spec.squares[0] * spec.square_mm / 1000.0, spec.squares[1] * spec.square_mm / 1000.0


def board_centre_b(spec: BoardConfig) -> np.ndarray:
    """Centre of the pattern in the board frame (m)."""
    w, h = pattern_size_m(spec)
    return np.array([w / 2.0, h / 2.0, 0.0])


def board_image(spec: BoardConfig, px_per_mm: float = 8.0) -> np.ndarray:
    """(H, W) uint8 image of the board with its margin, ``px_per_mm`` pixels per millimetre (print it so that
    one square measures ``square_mm``)."""
    board = make_board(spec)
    margin = int(round(spec.margin_mm * px_per_mm))
    w = int(round(spec.squares[0] * spec.square_mm * px_per_mm)) + 2 * margin
    h = int(round(spec.squares[1] * spec.square_mm * px_per_mm)) + 2 * margin
    return board.generateImage((w, h), marginSize=margin, borderBits=1)


def T_mesh_b(spec: BoardConfig) -> np.ndarray:
    """The board frame in the mesh frame (see ``board_mesh_obj``)."""
    w, h = pattern_size_m(spec)
    return se3.make(np.diag([1.0, -1.0, -1.0]), np.array([-w / 2.0, h / 2.0, 0.0]))


def board_mesh_obj(spec: BoardConfig, thickness_mm: float = 3.0) -> str:
    """Wavefront OBJ of the board as a thin box whose top face carries the board image (UV 0..1 over the face
    with the margin). Mesh frame: origin at the pattern centre on the top face, x along the columns, y against
    the rows (up the printed image), z out of the printed side; the box fills z in [-thickness, 0]."""
    w, h = pattern_size_m(spec)
    m = spec.margin_mm / 1000.0
    x0, x1, y0, y1, z0 = -w / 2 - m, w / 2 + m, -h / 2 - m, h / 2 + m, -thickness_mm / 1000.0
    corners = [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0), (x0, y0, z0), (x1, y0, z0), (x1, y1, z0),
               (x0, y1, z0)]
    lines = ["# ChArUco board "
             f"{spec.squares[0]}x{spec.squares[1]}, square {spec.square_mm} mm, marker {spec.marker_mm} mm, "
             f"{spec.dictionary}, margin {spec.margin_mm} mm (written by vgmvs.calibration.charuco)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in corners]
    # OBJ texture v runs up the image; vt 5 is a pixel of the white margin for the sides and the bottom
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", f"vt {0.5 * m / (x1 - x0):.6f} {0.5 * m / (y1 - y0):.6f}"]
    lines += ["vn 0 0 1", "vn 0 0 -1", "vn 0 -1 0", "vn 1 0 0", "vn 0 1 0", "vn -1 0 0"]
    faces = [(1, 2, 3, 1, 2, 3, 1), (1, 3, 4, 1, 3, 4, 1)]  # the top, textured
    sides = [(5, 7, 6, 2), (5, 8, 7, 2), (1, 5, 6, 3), (1, 6, 2, 3), (2, 6, 7, 4), (2, 7, 3, 4), (3, 7, 8, 5),
             (3, 8, 4, 5), (4, 8, 5, 6), (4, 5, 1, 6)]
    lines += [f"f {a}/{ta}/{n} {b}/{tb}/{n} {c}/{tc}/{n}" for a, b, c, ta, tb, tc, n in faces]
    lines += [f"f {a}/5/{n} {b}/5/{n} {c}/5/{n}" for a, b, c, n in sides]
    return "\n".join(lines) + "\n"


@dataclass
class Detection:
    """One image's board: ChArUco corner ids and pixels, their board points, and the board pose."""

    ids: np.ndarray  # (N,) ChArUco corner ids
    pixels: np.ndarray  # (N, 2) detected corners (px)
    points_b: np.ndarray  # (N, 3) the same corners in the board frame (m)
    n_markers: int  # ArUco markers found
    T_c_b: np.ndarray  # board pose in the camera frame (PnP)
    rms_px: float  # reprojection RMS of the corners under T_c_b


class BoardDetector:
    """Finds the board in RGB images and solves its pose with the frame's intrinsics (no distortion unless
    given: the simulator's camera has none)."""

    def __init__(self, spec: BoardConfig, min_corners: int = 8) -> None:
        import cv2

        self._cv2 = cv2
        self.spec = spec
        self.board = make_board(spec)
        self.detector = cv2.aruco.CharucoDetector(self.board)
        self.min_corners = min_corners

    def detect(self, rgb: np.ndarray, K: np.ndarray, dist: np.ndarray | None = None) -> tuple[Detection | None, str]:
        """(detection, "") or (None, why not)."""
        cv2 = self._cv2
        grey = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
        corners, ids, marker_corners, marker_ids = self.detector.detectBoard(grey)
        n_markers = 0 if marker_ids is None else len(marker_ids)
        n = 0 if ids is None else len(ids)
        if n < self.min_corners:
            return None, f"{n} corners ({n_markers} markers), need {self.min_corners}"
        if self.board.checkCharucoCornersCollinear(ids):
            return None, f"{n} corners, all on one line"
        points_b, pixels = self.board.matchImagePoints(corners, ids)
        points_b = points_b.reshape(-1, 3).astype(np.float64)
        pixels = pixels.reshape(-1, 2).astype(np.float64)
        K = np.asarray(K, dtype=np.float64)
        dist = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
        # IPPE is the planar-target solution; LM then refines it on all corners
        ok, rvec, tvec = cv2.solvePnP(points_b, pixels, K, dist, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            return None, f"{n} corners, PnP failed"
        rvec, tvec = cv2.solvePnPRefineLM(points_b, pixels, K, dist, rvec, tvec)
        proj, _ = cv2.projectPoints(points_b, rvec, tvec, K, dist)
        rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - pixels) ** 2, axis=1))))
        T_c_b = se3.make(cv2.Rodrigues(rvec)[0], tvec.ravel())
        return Detection(ids.ravel().astype(int), pixels, points_b, n_markers, T_c_b, rms), ""
