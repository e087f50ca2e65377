"""Anchored readings: every image is read against one fixed view of the scene, the anchor, and two readings
are composed.

A stand-in trained against one image per scene reads every view *relative to that image* well, and an arbitrary
pair badly (``docs/stand_in.md``). Keeping that image as the anchor A, the pose of the reference R in the
current view C is composed from two readings the model knows how to make::

    T_C_R = T_C_A · T_R_A⁻¹

The loop's fixed point is then where the readings of C and R agree, so C = R gives the identity exactly,
whatever the model's error at R. The composition commutes with the shipped metric adapters (``sim3`` conjugates
by a rotation and scales translations, ``finetune`` scales translations: both are group homomorphisms of SE(3)),
so the loop may adapt the composed pose as it adapts any other.

An anchor ships beside its checkpoint, ``<model folder>/anchors/<name>.json`` with ``<name>.png``: the image as
the camera delivered it, its intrinsics, the model input size it was read at and how it was made
(``vgmvs vggt anchor``). Optionally its metric depth ``<name>.depth.npy`` (float32 metres at the image's
resolution, 0 where the ray hit nothing) and a tool mask ``<name>.tool.png`` (255 on the tool), named in the
JSON as ``"depth"`` and ``"tool_mask"``: the correspondence reading (``estimator.reading: correspondences``)
needs the depth to make the anchor's patches 3D points. No torch here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.config import ConfigError
from vgmvs.outputs import read_json_document
from vgmvs.types import Frame, RelativePose

FORMAT = "vgmvs-anchor/1"
# a reference whose intrinsics (scaled to the anchor's image size) differ more than this from the anchor's was
# taken by another camera: its readings against the anchor would be off by the focal ratio
_MAX_FOCAL_MISMATCH = 0.02


@dataclass
class Anchor:
    """One anchor view: the image (uint8 RGB), its intrinsics and where it came from; optionally its metric
    depth and which pixels show the tool."""

    name: str
    rgb: np.ndarray
    K: np.ndarray
    input_hw: tuple[int, int] | None  # the model input size the anchor was read at (None: not recorded)
    meta: dict[str, Any] = field(default_factory=dict)  # scene, robot, renderer, T_w_e, T_e_c, the command
    depth: np.ndarray | None = None  # (H, W) float32 z-depth (m) at the image's resolution; 0 or NaN: no surface
    tool_mask: np.ndarray | None = None  # (H, W) bool, True on the tool (moves with the camera)

    def __post_init__(self) -> None:
        hw = self.rgb.shape[:2]
        for what, a in (("depth", self.depth), ("tool_mask", self.tool_mask)):
            if a is not None and a.shape != hw:
                raise ValueError(f"anchor {self.name!r}: {what} is {a.shape[0]}x{a.shape[1]}, the image "
                                 f"{hw[0]}x{hw[1]}; give it at the image's resolution")

    def frame(self) -> Frame:
        T_w_e = self.meta.get("T_w_e")
        return Frame(rgb=self.rgb, K=self.K, timestamp=0.0, depth=self.depth,
                     T_w_e=None if T_w_e is None else np.asarray(T_w_e, dtype=np.float64))

    def check_camera(self, frame: Frame, what: str = "the reference") -> None:
        """Raise ValueError when ``frame`` was taken by a camera of other focal lengths than the anchor's."""
        h, w = self.rgb.shape[:2]
        H, W = frame.hw
        if abs(H / W - h / w) > 0.01:
            raise ValueError(f"anchor {self.name!r}: {what} is {H}x{W}, the anchor {h}x{w} (another aspect ratio); "
                             "use a camera of the anchor's aspect, or record an anchor with this one "
                             "(vgmvs vggt anchor)")
        fx, fy = frame.K[0, 0] * w / W, frame.K[1, 1] * h / H
        rel = max(abs(fx / self.K[0, 0] - 1.0), abs(fy / self.K[1, 1] - 1.0))
        if rel > _MAX_FOCAL_MISMATCH:
            raise ValueError(f"anchor {self.name!r}: {what}'s focal length differs from the anchor's by "
                             f"{100 * rel:.1f} %; record an anchor with this camera (vgmvs vggt anchor)")


def anchor_folder(checkpoint: str | Path) -> Path:
    """Where a checkpoint's anchors live: ``anchors/`` beside it."""
    return Path(checkpoint).parent / "anchors"


def list_anchors(checkpoint: str | Path) -> list[str]:
    folder = anchor_folder(checkpoint)
    return sorted(p.stem for p in folder.glob("*.json")) if folder.is_dir() else []


def load_anchor(checkpoint: str | Path | None, name: str | None) -> Anchor:
    """The anchor ``name`` of ``checkpoint`` (a name in its ``anchors/`` folder, or a path to an anchor JSON);
    ``name`` None takes the checkpoint's only anchor. One-line ConfigError when there is none to take."""
    if name is not None and name.endswith(".json"):
        return read_anchor(Path(name))
    if checkpoint is None:
        raise ConfigError("estimator.anchored: a model without a checkpoint has no anchor; set estimator.anchor to "
                          "an anchor file (.json, written by `vgmvs vggt anchor`)")
    names = list_anchors(checkpoint)
    if not names:
        raise ConfigError(f"estimator.anchored: {checkpoint} ships no anchor ({anchor_folder(checkpoint)}/*.json); "
                          "record one with `vgmvs vggt anchor RUN_CONFIG --out "
                          f"{anchor_folder(checkpoint)}` or set anchored: false")
    if name is None:
        if len(names) > 1:
            raise ConfigError(f"estimator.anchor: {checkpoint} has several anchors ({', '.join(names)}); name one")
        name = names[0]
    if name not in names:
        raise ConfigError(f"estimator.anchor: {checkpoint} has no anchor {name!r} (it has: {', '.join(names)})")
    return read_anchor(anchor_folder(checkpoint) / f"{name}.json")


def read_anchor(path: Path) -> Anchor:
    import cv2

    if not path.is_file():
        raise ConfigError(f"{path}: anchor file not found; record one with `vgmvs vggt anchor RUN_CONFIG`")
    doc = read_json_document(path, FORMAT, "anchor file")
    image = path.parent / doc["image"]
    bgr = cv2.imread(str(image), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ConfigError(f"{image}: the anchor's image is missing or unreadable")
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    K = np.asarray(doc["K"], dtype=np.float64)
    hw = doc.get("input_hw")
    depth = tool = None
    if doc.get("depth") is not None:
        depth = np.load(_named_file(path, doc["depth"], "depth"), allow_pickle=False).astype(np.float32)
    if doc.get("tool_mask") is not None:
        m = cv2.imread(str(_named_file(path, doc["tool_mask"], "tool mask")), cv2.IMREAD_GRAYSCALE)
        if m is None:
            raise ConfigError(f"{path.parent / doc['tool_mask']}: the anchor's tool mask is unreadable")
        tool = m > 127
    for what, a in (("depth", depth), ("tool mask", tool)):
        if a is not None and a.shape != rgb.shape[:2]:
            raise ConfigError(f"{path}: the anchor's {what} is {a.shape[0]}x{a.shape[1]}, its image "
                              f"{rgb.shape[0]}x{rgb.shape[1]}; record the anchor again (vgmvs vggt anchor)")
    meta = {k: v for k, v in doc.items()
            if k not in ("format", "name", "image", "K", "input_hw", "depth", "tool_mask")}
    return Anchor(name=doc.get("name", path.stem), rgb=rgb, K=K, input_hw=None if hw is None else tuple(hw),
                  meta=meta, depth=depth, tool_mask=tool)


def _named_file(path: Path, name: str, what: str) -> Path:
    f = path.parent / name
    if not f.is_file():
        raise ConfigError(f"{f}: the anchor's {what} (named in {path.name}) is missing; record the anchor again "
                          "(vgmvs vggt anchor) or drop the entry")
    return f


def write_anchor(folder: Path, anchor: Anchor) -> Path:
    """``folder/<name>.png`` (lossless) and ``folder/<name>.json``, and the depth (``<name>.depth.npy``) and
    tool mask (``<name>.tool.png``) when the anchor has them; returns the JSON's path."""
    import cv2

    from vgmvs.outputs import to_jsonable

    folder.mkdir(parents=True, exist_ok=True)
    png = folder / f"{anchor.name}.png"
    if not cv2.imwrite(str(png), np.ascontiguousarray(anchor.rgb[:, :, ::-1])):
        raise OSError(f"{png}: could not write the anchor image")
    doc = {"format": FORMAT, "name": anchor.name, "image": png.name, "K": anchor.K,
           "input_hw": None if anchor.input_hw is None else list(anchor.input_hw)}
    if anchor.depth is not None:
        npy = folder / f"{anchor.name}.depth.npy"
        np.save(npy, np.ascontiguousarray(anchor.depth, dtype=np.float32), allow_pickle=False)
        doc["depth"] = npy.name
    if anchor.tool_mask is not None:
        mask = folder / f"{anchor.name}.tool.png"
        if not cv2.imwrite(str(mask), np.where(anchor.tool_mask, 255, 0).astype(np.uint8)):
            raise OSError(f"{mask}: could not write the anchor's tool mask")
        doc["tool_mask"] = mask.name
    doc.update({k: v for k, v in anchor.meta.items() if k not in doc})
    path = folder / f"{anchor.name}.json"
    path.write_text(json.dumps(to_jsonable(doc), indent=2) + "\n")
    return path


def compose(current: RelativePose, reference: RelativePose) -> RelativePose:
    """``T_C_R = T_C_A · T_R_A⁻¹`` from the readings of the current image (``T_C_A``) and of the reference
    (``T_R_A``), both against the anchor. ``info`` is the current reading's, plus the reference's reading."""
    T = current.T_c_c0 @ se3.inv(reference.T_c_c0)
    info = {**current.info, "anchored": True,
            "anchor_ref_t_model": float(np.linalg.norm(reference.T_c_c0[:3, 3])),  # model units, unadapted
            "anchor_ref_deg": float(np.degrees(se3.angle(reference.T_c_c0)))}
    return RelativePose(T_c_c0=T, metric=current.metric and reference.metric, info=info)
