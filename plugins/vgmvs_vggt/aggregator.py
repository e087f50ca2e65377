"""Alternating-attention aggregators of VGGT-Ω and VGGT, with a reference-image cache.

Token order per frame: [camera(1), register(R), patches(h*w, row-major)]. ``camera_token`` [1, 2, 1, C] and
``register_token`` [1, 2, R, C]: slot 0 for frame 0 (the reference), slot 1 for every other frame. Each layer is
a frame block on [B*S, T, C] followed by an inter-frame block on [B, S*T, C] (frame-major); a layer's output is
``cat([frame_block_out, inter_frame_block_out], -1)`` (2C).

Reference caching: the patch embedding and frame block 0 of frame 0 depend only on the reference image, so
``encode_reference`` computes them once (a :class:`ReferenceTokens`), and ``forward(images, reference=...)``
then runs the current frames only through those two stages.

``pose_only=True`` returns only what the camera head reads: the last layer, camera+register tokens only (the
last inter-frame block is run with those tokens as the only queries); the other list entries are None.

Both frame orders at once (symmetric inference): ``forward_both_orders(current, reference)`` runs the pair
(reference, current) and the swapped pair (current, reference) as one batch of two sequences. Per-frame work
is shared where it does not depend on the order: the current image's patch embedding is computed once, the
reference's frame block 0 in slot 0 is the cached one and in slot 1 it is cached too (``encode_reference(...,
both_slots=True)``); only frame block 0 of the current image runs twice (once per slot of the special tokens).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from .config import OmegaAggregatorConfig, OmegaModelConfig, VggtAggregatorConfig, VggtModelConfig
from .dinov2 import DinoV2
from .dinov3 import DinoV3, RopeEmbedding
from .layers import Block, Rope

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class ReferenceTokens:
    """The reference image's work that does not depend on the current image (see module docstring)."""

    patch_tokens: Tensor  # [1, h*w, C] normalised patch-embed tokens of the reference
    frame0_tokens: Tensor  # [1, T, C] output of frame block 0 for the reference (slot-0 special tokens)
    image_hw: tuple[int, int]  # (H, W) of the preprocessed reference image
    # [1, T, C] frame block 0 for the reference as a non-first frame (slot-1 special tokens); set by
    # ``encode_reference(..., both_slots=True)``, used by ``forward_both_orders``
    frame0_tokens_slot1: Tensor | None = None


class _AggregatorBase(nn.Module):
    patch_embed: nn.Module
    frame_blocks: nn.ModuleList
    inter_types: list[str]
    patch_size: int
    patch_token_start: int

    def _register_norm_buffers(self) -> None:
        self.register_buffer("_resnet_mean", torch.tensor(IMAGENET_MEAN).view(1, 1, 3, 1, 1), persistent=False)
        self.register_buffer("_resnet_std", torch.tensor(IMAGENET_STD).view(1, 1, 3, 1, 1), persistent=False)

    # -- hooks the variants define
    def _inter_block(self, idx: int) -> Block:
        raise NotImplementedError

    def _frame_rope(self, h: int, w: int) -> Rope | None:
        raise NotImplementedError

    def _inter_rope(self, frame_rope: Rope | None, num_frames: int) -> Rope | None:
        raise NotImplementedError

    def _is_cached(self, idx: int) -> bool:
        raise NotImplementedError

    # -- shared machinery
    @property
    def depth(self) -> int:
        return len(self.frame_blocks)

    def _embed(self, images: Tensor) -> Tensor:
        """images [B, S, 3, H, W] in [0, 1] -> patch tokens [B*S, h*w, C]."""
        B, S, C, H, W = images.shape
        if C != 3:
            raise ValueError(f"expected 3 input channels, got {C}")
        if H % self.patch_size or W % self.patch_size:
            raise ValueError(f"image size {H}x{W} is not a multiple of the patch size {self.patch_size}")
        x = (images - self._resnet_mean) / self._resnet_std
        x = x.to(self.camera_token.dtype) if not torch.is_autocast_enabled(x.device.type) else x
        return self.patch_embed(x.reshape(B * S, C, H, W))

    def _special(self, batch: int, num_frames: int, first: bool) -> Tensor:
        """Camera+register tokens [B*S, 1+R, C]: slot 0 for frame 0 if ``first``, slot 1 for the others."""
        both = torch.cat([self.camera_token, self.register_token], dim=2)  # [1, 2, 1+R, C]
        rest = both[:, 1:2].expand(batch, num_frames - int(first), -1, -1)
        if first:
            rest = torch.cat([both[:, 0:1].expand(batch, 1, -1, -1), rest], dim=1)
        return rest.reshape(batch * num_frames, *both.shape[2:])

    def encode_reference(self, image: Tensor, both_slots: bool = False) -> ReferenceTokens:
        """image [1, 3, H, W] or [1, 1, 3, H, W] in [0, 1] -> the reference's cacheable tokens.

        ``both_slots`` also runs frame block 0 with the slot-1 special tokens (the reference as the second
        frame), which ``forward_both_orders`` needs.
        """
        if image.dim() == 4:
            image = image[:, None]
        if image.shape[:2] != (1, 1):
            raise ValueError(f"encode_reference takes one image, got shape {tuple(image.shape)}")
        H, W = image.shape[-2:]
        patches = self._embed(image)
        tokens = torch.cat([self._special(1, 1, first=True).to(patches.dtype), patches], dim=1)
        rope = self._frame_rope(H // self.patch_size, W // self.patch_size)
        frame0 = self.frame_blocks[0](tokens, rope)
        slot1 = None
        if both_slots:
            tokens1 = torch.cat([self._special(1, 1, first=False).to(patches.dtype), patches], dim=1)
            slot1 = self.frame_blocks[0](tokens1, rope)
        return ReferenceTokens(patch_tokens=patches, frame0_tokens=frame0, image_hw=(int(H), int(W)),
                               frame0_tokens_slot1=slot1)

    def forward(
        self, images: Tensor, reference: ReferenceTokens | None = None, pose_only: bool = False
    ) -> list[Tensor | None]:
        """Aggregated token list (one entry per layer, None where not cached).

        images: [B, S, 3, H, W] in [0, 1], frame 0 = reference. With ``reference`` (from ``encode_reference``)
        ``images`` holds only the other frames and the reference is frame 0 of the result.
        """
        if images.dim() == 4:
            images = images[None]
        B, Sc, _, H, W = images.shape
        h, w = H // self.patch_size, W // self.patch_size
        if reference is not None and reference.image_hw != (H, W):
            raise ValueError(f"reference was encoded at {reference.image_hw}, current images are {(H, W)}")
        patches = self._embed(images)
        if reference is None:
            return self.forward_from_patches(patches.view(B, Sc, *patches.shape[1:]), (H, W), pose_only)
        special = self._special(B, Sc, first=False).to(patches.dtype)
        tokens = torch.cat([special, patches], dim=1)  # [B*Sc, T, C]
        T, C = tokens.shape[1], tokens.shape[2]
        frame_rope = self._frame_rope(h, w)
        cur = self.frame_blocks[0](tokens, frame_rope).view(B, Sc, T, C)
        ref = reference.frame0_tokens.to(cur.dtype).expand(B, -1, -1)[:, None]
        frame0 = torch.cat([ref, cur], dim=1)  # [B, S, T, C]
        return self._alternate(tokens, frame0, B, Sc + 1, frame_rope, pose_only)

    def forward_from_patches(self, patches: Tensor, image_hw: tuple[int, int], pose_only: bool = False
                             ) -> list[Tensor | None]:
        """``forward`` from the patch embedding's output [B, S, h*w, C] of images of size ``image_hw``: a
        fine-tune that keeps the patch embedding frozen computes it once per image (``trainable: attention``)."""
        B, S = patches.shape[:2]
        flat = patches.reshape(B * S, *patches.shape[2:])
        tokens = torch.cat([self._special(B, S, first=True).to(flat.dtype), flat], dim=1)  # [B*S, T, C]
        rope = self._frame_rope(image_hw[0] // self.patch_size, image_hw[1] // self.patch_size)
        return self._alternate(tokens, None, B, S, rope, pose_only)

    def forward_both_orders(self, images: Tensor, reference: ReferenceTokens, pose_only: bool = True
                            ) -> list[Tensor | None]:
        """One current image [1, 3, H, W] or [1, 1, 3, H, W] -> the token list of a batch of two sequences:
        batch 0 is (reference, current), batch 1 is (current, reference). ``reference`` must come from
        ``encode_reference(..., both_slots=True)``. See the module docstring for what is shared."""
        if images.dim() == 4:
            images = images[:, None]
        if images.shape[:2] != (1, 1):
            raise ValueError(f"forward_both_orders takes one current image, got shape {tuple(images.shape)}")
        if reference.frame0_tokens_slot1 is None:
            raise ValueError("the reference was encoded without both_slots=True")
        H, W = images.shape[-2:]
        if reference.image_hw != (H, W):
            raise ValueError(f"reference was encoded at {reference.image_hw}, current images are {(H, W)}")
        patches = self._embed(images)  # [1, h*w, C], shared by both orders
        both = torch.cat([self.camera_token, self.register_token], dim=2)[0].to(patches.dtype)  # [2, 1+R, C]
        tokens = torch.cat([both, patches.expand(2, -1, -1)], dim=1)  # the current image in slot 0 and in slot 1
        frame_rope = self._frame_rope(H // self.patch_size, W // self.patch_size)
        cur = self.frame_blocks[0](tokens, frame_rope)  # [2, T, C]
        ref0 = reference.frame0_tokens.to(cur.dtype)
        ref1 = reference.frame0_tokens_slot1.to(cur.dtype)
        frame0 = torch.stack([torch.cat([ref0, cur[1:2]]), torch.cat([cur[0:1], ref1])])  # [2, 2, T, C]
        return self._alternate(None, frame0, 2, 2, frame_rope, pose_only)

    def _alternate(self, tokens: Tensor | None, frame0: Tensor | None, B: int, S: int, frame_rope: Rope | None,
                   pose_only: bool) -> list[Tensor | None]:
        """The alternating layers on [B*S, T, C] tokens; ``frame0`` [B, S, T, C] replaces layer 0's frame
        block when given (the frames' frame-block-0 outputs were computed by the caller)."""
        T, C = (frame0.shape[2], frame0.shape[3]) if frame0 is not None else (tokens.shape[1], tokens.shape[2])
        inter_rope = self._inter_rope(frame_rope, S)
        P = self.patch_token_start
        outputs: list[Tensor | None] = []
        for i in range(self.depth):
            last = i == self.depth - 1
            kind = self.inter_types[i]
            # ---- frame attention
            if i == 0 and frame0 is not None:
                frame_out = frame0
            elif pose_only and last and kind == "register":
                q = torch.arange(P, device=tokens.device)
                frame_out = self.frame_blocks[i](tokens.view(B * S, T, C), frame_rope, q).view(B, S, P, C)
            else:
                frame_out = self.frame_blocks[i](tokens.view(B * S, T, C), frame_rope).view(B, S, T, C)
            # ---- inter-frame attention
            block = self._inter_block(i)
            if kind == "global":
                flat = frame_out.reshape(B, S * T, C)
                if pose_only and last:
                    q = (torch.arange(S, device=flat.device)[:, None] * T + torch.arange(P, device=flat.device))
                    tokens = block(flat, inter_rope, q.flatten()).view(B, S, P, C)
                else:
                    tokens = block(flat, inter_rope).view(B, S, T, C)
            elif kind == "register":
                spec = block(frame_out[:, :, :P].reshape(B, S * P, C)).view(B, S, P, C)
                tokens = spec if (pose_only and last) else torch.cat([spec, frame_out[:, :, P:]], dim=2)
            else:
                raise ValueError(f"unknown inter-frame attention type {kind!r}")
            if pose_only:
                outputs.append(torch.cat([frame_out[:, :, :P], tokens[:, :, :P]], dim=-1) if last else None)
            elif self._is_cached(i):
                outputs.append(torch.cat([frame_out, tokens], dim=-1))
            else:
                outputs.append(None)
        return outputs


class OmegaAggregator(_AggregatorBase):
    """VGGT-Ω: DINOv3 patch embed, RoPE in frame blocks only, 'global' or 'register' inter-frame blocks."""

    def __init__(self, cfg: OmegaModelConfig) -> None:
        super().__init__()
        a: OmegaAggregatorConfig = cfg.aggregator
        C = cfg.embed_dim
        self.patch_size = cfg.patch_size
        self.camera_token = nn.Parameter(torch.zeros(1, 2, 1, C))
        self.register_token = nn.Parameter(torch.zeros(1, 2, a.num_register_tokens, C))
        self.patch_embed = DinoV3(cfg.patch_embed, cfg.patch_size, C)
        self.rope_embed = RopeEmbedding(C // a.num_heads, a.rope_base, a.rope_normalize_coords)

        def block() -> Block:
            return Block(
                C, a.num_heads, mlp_ratio=a.mlp_ratio, norm_eps=a.norm_eps, qk_norm=a.qk_norm,
                mask_k_bias=a.mask_k_bias,
            )

        self.frame_blocks = nn.ModuleList(block() for _ in range(a.depth))
        self.inter_frame_blocks = nn.ModuleList(block() for _ in range(a.depth))
        for idx in (*a.register_attention_block_indices, *a.cached_layer_indices):
            if not 0 <= idx < a.depth:
                raise ValueError(f"block index {idx} out of range for aggregator depth {a.depth}")
        if a.depth - 1 not in a.cached_layer_indices:
            raise ValueError("the last aggregator layer must be cached: the camera head reads it")
        self.inter_types = ["register" if i in a.register_attention_block_indices else "global" for i in range(a.depth)]
        self.cached = frozenset(a.cached_layer_indices)
        self.patch_token_start = 1 + a.num_register_tokens
        self._register_norm_buffers()

    def _inter_block(self, idx: int) -> Block:
        return self.inter_frame_blocks[idx]

    def _frame_rope(self, h: int, w: int) -> Rope:
        return self.rope_embed(h, w)

    def _inter_rope(self, frame_rope: Rope | None, num_frames: int) -> None:
        return None

    def _is_cached(self, idx: int) -> bool:
        return idx in self.cached


class VggtAggregator(_AggregatorBase):
    """VGGT: DINOv2-reg patch embed, RoPE2D (positions (y+1, x+1), special tokens at 0) in frame AND global
    blocks; every layer is output."""

    def __init__(self, cfg: VggtModelConfig) -> None:
        super().__init__()
        a: VggtAggregatorConfig = cfg.aggregator
        C = cfg.embed_dim
        self.patch_size = cfg.patch_size
        self.rope_base = a.rope_base
        self.head_dim = C // a.num_heads
        self.camera_token = nn.Parameter(torch.zeros(1, 2, 1, C))
        self.register_token = nn.Parameter(torch.zeros(1, 2, a.num_register_tokens, C))
        self.patch_embed = DinoV2(cfg.patch_embed, cfg.patch_size, C, a.num_register_tokens)

        def block() -> Block:
            return Block(C, a.num_heads, mlp_ratio=a.mlp_ratio, norm_eps=a.norm_eps, qk_norm=a.qk_norm,
                         qk_norm_first=False)

        self.frame_blocks = nn.ModuleList(block() for _ in range(a.depth))
        self.global_blocks = nn.ModuleList(block() for _ in range(a.depth))
        self.inter_types = ["global"] * a.depth
        self.patch_token_start = 1 + a.num_register_tokens
        self._register_norm_buffers()

    def _inter_block(self, idx: int) -> Block:
        return self.global_blocks[idx]

    def _frame_rope(self, h: int, w: int) -> Rope | None:
        if self.rope_base <= 0:
            return None
        d = self.head_dim // 2
        dev = self.camera_token.device
        inv_freq = 1.0 / (self.rope_base ** (torch.arange(0, d, 2, device=dev).float() / d))
        ys = torch.arange(h, device=dev).repeat_interleave(w) + 1
        xs = torch.arange(w, device=dev).repeat(h) + 1
        zeros = torch.zeros(self.patch_token_start, dtype=ys.dtype, device=dev)
        ys, xs = torch.cat([zeros, ys]), torch.cat([zeros, xs])

        def table(pos: Tensor) -> tuple[Tensor, Tensor]:
            ang = pos.float()[:, None] * inv_freq[None, :]
            ang = torch.cat([ang, ang], dim=-1)
            return ang.cos(), ang.sin()

        (cy, sy), (cx, sx) = table(ys), table(xs)
        return Rope(torch.cat([sy, sx], dim=-1), torch.cat([cy, cx], dim=-1), split=True)

    def _inter_rope(self, frame_rope: Rope | None, num_frames: int) -> Rope | None:
        return None if frame_rope is None else frame_rope.repeat(num_frames)

    def _is_cached(self, idx: int) -> bool:
        return True
