"""Config classes of the IBVS plugin: pydantic only (no cv2/torch), so YAML validates fast.

Units follow the project: metres, radians, seconds inside; the field comments give each unit.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AdaptiveGain(_Strict):
    """lambda(x) = (l0 - linf) exp(-dl0 x / (l0 - linf)) + linf, x = ||e||_inf (normalized image units).

    l0 is the gain at zero error, linf the gain for large errors, dl0 the slope lambda'(0) (ViSP vpAdaptiveGain).
    """

    l0: float = Field(gt=0)  # 1/s, gain at x = 0
    linf: float = Field(gt=0)  # 1/s, gain as x -> inf
    dl0: float = Field(gt=0)  # 1/s per unit of x, slope at x = 0

    @model_validator(mode="after")
    def _check(self) -> AdaptiveGain:
        if self.l0 <= self.linf:
            raise ValueError(f"adaptive gain needs l0 > linf, got l0={self.l0}, linf={self.linf}")
        return self


class IbvsConfig(_Strict):
    """Point-feature IBVS law v = -lambda L+ e (Chaumette & Hutchinson 2006), integrated over dt on SE(3).

    The loop's thresholds apply to the integrated increment |v| dt, so the camera stops about
    tau / (lambda dt) from the target: at 30 Hz, gain 10 stops ~3x tau away; raise the gain (or use the
    adaptive gain, which grows near zero error) for tighter convergence.
    """

    gain: float = Field(10.0, gt=0)  # 1/s, constant lambda (used when `adaptive` is not set)
    adaptive: AdaptiveGain | None = None  # optional adaptive gain; replaces `gain` when set
    interaction: Literal["current", "desired", "mean"] = "current"  # which L: L(s, Z), L(s*, Z*) or their mean
    depth_fallback: Literal["desired", "constant"] = "desired"  # when the current depth is missing: Z* or Z_const
    depth_constant_m: float = Field(0.2, gt=0)  # m, depth used when neither Z nor Z* is known
    max_linear_speed: float = Field(0.1, gt=0)  # m/s; the whole twist is scaled down to respect it
    max_angular_speed: float = Field(0.5, gt=0)  # rad/s; same, the twist's direction is kept
    ema_alpha: float = Field(1.0, gt=0, le=1)  # twist smoothing v_k = a v + (1 - a) v_{k-1}; 1 = no smoothing
    min_points: int = Field(4, ge=3)  # fewer features -> EstimationError("few_features")


Box = tuple[float, float, float, float]


class ToolMaskConfig(_Strict):
    """Exclude pixels showing what moves with the camera (fingers, held part): their feature error is always 0."""

    auto: bool = False  # build the mask from depth on the start frame (pixels whose depth equals the reference's)
    tol_m: float = Field(0.001, gt=0)  # m, |depth - reference depth| below which a pixel counts as static
    dilate_px: int = Field(4, ge=0)  # grow the automatic mask by this many pixels
    exclude_boxes: list[Box] = []  # fixed image boxes (u0, v0, u1, v1) as fractions of width / height


class OrbIbvsConfig(_Strict):
    """ORB keypoints on the reference and the current image (native resolution) -> matched points."""

    n_features: int = Field(2000, ge=10)  # ORB keypoints per image
    scale_factor: float = Field(1.2, gt=1)  # ORB pyramid scale step
    n_levels: int = Field(8, ge=1)  # ORB pyramid levels
    fast_threshold: int = Field(10, ge=1)  # FAST corner threshold (grey levels); lower finds more on weak texture
    matching: Literal["ratio", "cross_check"] = "ratio"  # Lowe ratio test on 2-NN, or mutual best match
    ratio: float = Field(0.8, gt=0, le=1)  # ratio-test threshold (best / second-best Hamming distance)
    max_hamming: int = Field(64, ge=1, le=256)  # bits; matches farther than this are dropped
    # exact Hamming search backend (vgmvs_ibvs.hamming): faiss (3x faster, vgmvs[fast]) when installed, else
    # OpenCV; both give the same matches
    matcher: Literal["auto", "faiss", "opencv"] = "auto"
    geometric: Literal["homography", "fundamental", "none"] = "fundamental"  # RANSAC model for verification
    ransac_px: float = Field(2.0, gt=0)  # pixels, RANSAC inlier threshold
    grid: tuple[int, int] = (8, 8)  # spatial spread: cells (rows, cols) over the current image
    per_cell: int = Field(4, ge=1)  # best (lowest-distance) matches kept per grid cell
    max_points: int = Field(200, ge=4)  # cap on returned points
    min_points: int = Field(4, ge=4)  # fewer non-collinear points -> EstimationError("few_features")
    tool_mask: ToolMaskConfig = ToolMaskConfig()  # off by default


class DenseSiftConfig(_Strict):
    """Weight-free dense descriptor: OpenCV SIFT computed at every patch centre (no detection).

    Results made with it are NOT ART-VS with DINOv2; they are labelled `dense_sift (weight-free)`.
    """

    type: Literal["dense_sift"] = "dense_sift"
    patch: int = Field(14, ge=4)  # pixels of the resized image per patch (the ViT-S/14 grid)
    support: float = Field(2.0, gt=0)  # SIFT keypoint diameter in patches (descriptor support)
    root_sift: bool = True  # Hellinger (RootSIFT) mapping before L2 normalisation
    min_contrast: float = Field(0.01, ge=0)  # mean gradient magnitude (grey 0-1 per pixel) below which a patch
    # gets a zero descriptor: smooth shading normalises to near-identical descriptors that match anywhere


class Dinov2Config(_Strict):
    """DINOv2 ViT patch tokens (the project's own implementation), weights from a local official checkpoint."""

    type: Literal["dinov2"] = "dinov2"
    arch: Literal["vits14", "vitb14"] = "vits14"  # official DINOv2 release without registers
    checkpoint: str  # local path to dinov2_vits14_pretrain.pth / ..vitb14.. (torch.load) or a .safetensors
    device: str = "cpu"  # torch device, e.g. "cuda"
    half: bool = False  # run in float16 (GPU only)


class ArtVsConfig(_Strict):
    """ART-VS (adaptive-resolution tiling) on dense patch descriptors; `grid: 1` is ViT-VS (no tiling).

    `descriptor` is required so that every result.json states which backend produced it.
    """

    descriptor: DenseSiftConfig | Dinov2Config = Field(discriminator="type")  # dense descriptor backend
    native_hw: tuple[int, int] = (224, 224)  # pixels (H, W): backbone input size n (coarse phase, one tile)
    grid: int = Field(2, ge=1)  # G: tiled phase resizes both images to G*n and matches tile k to tile k
    tau: float = Field(0.2, gt=0, lt=1)  # switch to tiling once mean pixel error <= tau * its initial value
    n_pairs: int = Field(24, ge=4)  # pairs returned per frame (top by cosine similarity)
    pairs_per_tile: int = Field(12, ge=1)  # pairs kept per tile before pooling
    min_similarity: float = Field(0.0, ge=-1, le=1)  # mutual matches need a cosine similarity above this
    tool_mask: ToolMaskConfig = ToolMaskConfig()  # off by default

    @model_validator(mode="after")
    def _check(self) -> ArtVsConfig:
        p = 14 if self.descriptor.type == "dinov2" else self.descriptor.patch
        h, w = self.native_hw
        if h % p or w % p:
            raise ValueError(f"native_hw {self.native_hw} must be multiples of the patch size {p}")
        return self
