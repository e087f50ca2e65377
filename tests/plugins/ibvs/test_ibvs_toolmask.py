"""The tool mask: pixels whose depth never changes (rigid with the camera) are excluded, once, from the start frame."""

from __future__ import annotations

import numpy as np
from vgmvs_ibvs.features import ToolMask

from vgmvs.types import Frame

K = np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])


def _frame(depth):
    return Frame(rgb=np.zeros((48, 64, 3), np.uint8), K=K, timestamp=0.0, depth=depth.astype(np.float32))


def test_mask_built_from_first_moved_frame_and_frozen():
    """Unmoved frames are skipped; the first moved one marks the static block; later frames change nothing."""
    d0 = np.full((48, 64), 0.3)
    d0[30:, 10:40] = 0.05  # the tool
    tool = ToolMask(auto=True, dilate_px=0)
    tool.set_reference(_frame(d0))
    tool.update(_frame(d0))  # not moved yet: everything static -> do not freeze
    assert not tool.frozen and not tool.mask.any()
    moved = d0 + 0.01
    moved[30:, 10:40] = 0.05
    tool.update(_frame(moved))
    assert tool.frozen
    assert tool.mask[30:, 10:40].all() and tool.mask.sum() == 18 * 30
    tool.update(_frame(d0))  # frozen: no change
    assert tool.mask.sum() == 18 * 30
    assert tool.excluded(np.array([[20.0, 40.0], [50.0, 5.0]])).tolist() == [True, False]


def test_boxes_only_and_off_by_default():
    """exclude_boxes mask fixed regions; with auto off nothing else is added."""
    tool = ToolMask(auto=False, exclude_boxes=[(0.0, 0.5, 0.5, 1.0)])
    tool.set_reference(_frame(np.full((48, 64), 0.3)))
    tool.update(_frame(np.full((48, 64), 0.2)))
    assert tool.mask[24:, :32].all() and tool.mask.sum() == 24 * 32
