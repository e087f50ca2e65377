"""The on-disk scene dataset: image–pose pairs recorded around a target (paper Sec. III-E).

Layout of a dataset folder::

    meta.json       K, image size, nominal T_e_c, target T_w_e0, reference index, how it was made
    frames.jsonl    one JSON line per image: index, image file, timestamp, T_w_e (row-major 16 floats)
    images/000000.png ...

Writing is append-only and resumable: an image is written before its line, a line is flushed as soon as it
is written, and reopening a folder continues after the last complete line (a torn last line is dropped).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from vgmvs import se3
from vgmvs.outputs import to_jsonable as _jsonable

FORMAT = "vgmvs-scene-dataset"
VERSION = 1


def _write_png(path: Path, rgb: np.ndarray) -> None:
    import cv2

    tmp = path.with_name(path.stem + ".tmp.png")
    if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    os.replace(tmp, path)  # atomic: a crash never leaves half an image under the final name


def _read_png(path: Path) -> np.ndarray:
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FileNotFoundError(f"{path}: image missing or unreadable")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _read_lines(path: Path) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break  # a torn last line from an interrupted write
    return rows


class DatasetWriter:
    """Appends frames to a dataset folder; ``DatasetWriter(path, meta)`` resumes an existing one."""

    def __init__(self, path: str | Path, meta: dict[str, Any]) -> None:
        self.path = Path(path)
        (self.path / "images").mkdir(parents=True, exist_ok=True)
        meta_path = self.path / "meta.json"
        meta = {"format": FORMAT, "version": VERSION, **meta}
        if meta_path.exists():
            old = json.loads(meta_path.read_text())
            for key in ("K", "image_hw", "T_e_c"):
                if key in meta and not np.allclose(np.asarray(old.get(key)), np.asarray(meta[key])):
                    raise ValueError(f"{self.path}: existing dataset has another {key}; use a new --out folder")
            meta = {**old, **meta}
        meta_path.write_text(json.dumps(_jsonable(meta), indent=2) + "\n")
        rows = _read_lines(self.path / "frames.jsonl")
        # rewrite without a torn tail so appends start on a clean line
        with open(self.path / "frames.jsonl", "w") as f:
            f.writelines(json.dumps(r) + "\n" for r in rows)
        self._rows = len(rows)
        self._file = open(self.path / "frames.jsonl", "a")

    def __len__(self) -> int:
        return self._rows

    def append(self, rgb: np.ndarray, timestamp: float, T_w_e: np.ndarray, **extra: Any) -> int:
        """Write one image and its stamped TCP pose; return its index."""
        index = self._rows
        name = f"images/{index:06d}.png"
        _write_png(self.path / name, rgb)
        row = {"index": index, "image": name, "timestamp": float(timestamp),
               "T_w_e": np.asarray(T_w_e, dtype=np.float64).reshape(16).tolist(), **_jsonable(extra)}
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()
        self._rows += 1
        return index

    def update_meta(self, **fields: Any) -> None:
        meta_path = self.path / "meta.json"
        meta = {**json.loads(meta_path.read_text()), **_jsonable(fields)}
        tmp = meta_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(meta, indent=2) + "\n")
        os.replace(tmp, meta_path)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SceneDataset:
    """Read access to a dataset folder. Poses are loaded at once; images on demand."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        meta_path = self.path / "meta.json"
        if not meta_path.exists():
            raise FileNotFoundError(f"{self.path}: not a vgmvs dataset (no meta.json); make one with `vgmvs collect`")
        self.meta: dict[str, Any] = json.loads(meta_path.read_text())
        self.rows = _read_lines(self.path / "frames.jsonl")
        self.T_w_e = np.array([np.reshape(r["T_w_e"], (4, 4)) for r in self.rows]).reshape(-1, 4, 4)
        self.timestamps = np.array([r["timestamp"] for r in self.rows], dtype=np.float64)

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def K(self) -> np.ndarray:
        return np.asarray(self.meta["K"], dtype=np.float64)

    @property
    def T_e_c(self) -> np.ndarray:
        """Nominal (calibrated) hand–eye the dataset was recorded with."""
        return np.asarray(self.meta["T_e_c"], dtype=np.float64)

    @property
    def T_w_e0(self) -> np.ndarray:
        """Target TCP pose (where the reference image was taken)."""
        return np.asarray(self.meta["T_w_e0"], dtype=np.float64)

    @property
    def reference_index(self) -> int:
        return int(self.meta.get("reference_index", 0))

    def image(self, i: int) -> np.ndarray:
        return _read_png(self.path / self.rows[i]["image"])

    def label_T_ei_e0(self, i: int, ref: int | None = None) -> np.ndarray:
        """Training label (eq:gt_delta): the reference TCP in the i-th TCP frame, inv(T_w_ei) @ T_w_e0."""
        T_w_ref = self.T_w_e0 if ref is None else self.T_w_e[ref]
        return se3.inv(self.T_w_e[i]) @ T_w_ref
