"""Checkpoints on the Hugging Face hub: ``hf://OWNER/REPO/PATH/IN/REPO[@REVISION]``.

``estimator.checkpoint`` (and every command that takes a checkpoint) accepts such a URI besides a local path.
It is resolved with ``huggingface_hub`` (the optional extra ``pip install "vgmvs[hub]"``) into the standard hub
cache (``HF_HOME`` / ``HF_HUB_CACHE``, default ``~/.cache/huggingface/hub``), with the token of ``HF_TOKEN`` or
a saved ``hf auth login``; with ``HF_HUB_OFFLINE=1`` it is served from that cache and the network is never used.

Every failure a user meets is one line (``HubError``): the extra is not installed; the repository is gated and
no token is set, or the token has no access yet (the message gives the model page, where access is requested);
no such repository, revision or file (for a file, the checkpoint files the revision has are listed); offline,
or the hub unreachable, and the file not in the cache.

The three VGGT-Ω checkpoints published upstream are in ``PUBLISHED`` (``vgmvs vggt inspect`` names them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vgmvs.config import ConfigError

SCHEME = "hf://"
HUB_URL = "https://huggingface.co"
CHECKPOINT_SUFFIXES = (".safetensors", ".pt", ".pth", ".bin", ".ckpt")
INSTALL_HINT = 'pip install "vgmvs[hub]"'


class HubError(ConfigError):
    """An ``hf://`` checkpoint cannot be had; the message is one line and says what to do."""


@dataclass(frozen=True)
class HubRef:
    """``hf://{repo_id}/{filename}[@{revision}]``."""

    repo_id: str  # OWNER/REPO
    filename: str  # path inside the repository
    revision: str | None = None  # branch, tag or commit; None: the default branch

    @property
    def uri(self) -> str:
        return f"{SCHEME}{self.repo_id}/{self.filename}" + (f"@{self.revision}" if self.revision else "")

    @property
    def model_page(self) -> str:
        return f"{HUB_URL}/{self.repo_id}"


@dataclass(frozen=True)
class PublishedCheckpoint:
    """A checkpoint published by the VGGT-Ω authors (upstream README, "Pretrained models")."""

    name: str
    filename: str
    resolution: int  # the image resolution it was trained for (long side, px)
    text_aligned: bool  # holds the text-alignment head (``text_alignment_head.*``), which vgmvs never runs
    note: str
    repo_id: str = "facebook/VGGT-Omega"  # gated: request access on the model page

    @property
    def uri(self) -> str:
        return f"{SCHEME}{self.repo_id}/{self.filename}"


PUBLISHED: dict[str, PublishedCheckpoint] = {
    c.filename: c
    for c in (
        PublishedCheckpoint("VGGT-Omega-1B-512", "vggt_omega_1b_512.pt", 512, False,
                            "recommended upstream for in-the-wild use, not for benchmarking"),
        PublishedCheckpoint("VGGT-Omega-1B-416-Reproduction", "vggt_omega_1b_416_reproduce.pt", 416, False,
                            "retrained upstream for benchmarking; the reference for benchmark comparisons"),
        PublishedCheckpoint("VGGT-Omega-1B-256-Text-Alignment", "vggt_omega_1b_256_text.pt", 256, True,
                            "text-aligned; its text-alignment head is skipped (the pose estimator does not use it)"),
    )
}


def is_hub_uri(value: Any) -> bool:
    return isinstance(value, str) and value.startswith(SCHEME)


def parse_hub_uri(uri: str) -> HubRef:
    """``hf://OWNER/REPO/FILE[@REVISION]`` -> HubRef; FILE may sit in folders, REVISION may hold slashes."""
    if not is_hub_uri(uri):
        raise HubError(f"{uri!r}: not a hub URI; expected {SCHEME}OWNER/REPO/FILE[@REVISION]")
    rest = uri[len(SCHEME):]
    revision = None
    parts = rest.split("/", 2)
    if len(parts) == 3 and "@" in parts[2]:
        parts[2], revision = parts[2].split("@", 1)
    if len(parts) < 3 or not all(parts) or revision == "":
        raise HubError(f"{uri!r}: expected {SCHEME}OWNER/REPO/FILE[@REVISION], "
                       f"e.g. {SCHEME}facebook/VGGT-Omega/vggt_omega_1b_512.pt")
    return HubRef(f"{parts[0]}/{parts[1]}", parts[2], revision)


def _hub(uri: str = "hf://"):
    try:
        import huggingface_hub
    except ImportError:
        raise HubError(f"{uri}: hf:// checkpoints need huggingface_hub, which is not installed: "
                       f"{INSTALL_HINT}") from None
    return huggingface_hub


def offline() -> bool:
    """HF_HUB_OFFLINE as huggingface_hub reads it, but at call time (the library reads it once, at import)."""
    value = os.environ.get("HF_HUB_OFFLINE")
    if value is not None:
        return value.strip().upper() in {"1", "ON", "YES", "TRUE"}
    try:
        from huggingface_hub import constants
    except ImportError:
        return False
    return bool(constants.HF_HUB_OFFLINE)


def _cache_dir() -> str:
    from huggingface_hub import constants

    return str(constants.HF_HUB_CACHE)


def list_checkpoint_files(ref: HubRef) -> list[str]:
    """The checkpoint files (``CHECKPOINT_SUFFIXES``) of the revision, from the hub (needs the network)."""
    api = _hub().HfApi()
    return sorted(f for f in api.list_repo_files(ref.repo_id, revision=ref.revision) if f.endswith(CHECKPOINT_SUFFIXES))


def _no_such_file(ref: HubRef) -> str:
    where = f"{ref.repo_id}@{ref.revision}" if ref.revision else ref.repo_id
    try:
        files = list_checkpoint_files(ref)
    except Exception as exc:  # the listing is a courtesy: say why it is missing, keep the one line
        listing = f"(its files could not be listed: {type(exc).__name__})"
    else:
        listing = "its checkpoint files: " + (", ".join(files) if files else "none (.pt/.safetensors)")
    return f"{ref.uri}: {where} has no file {ref.filename!r}; {listing}"


def explain(ref: HubRef, exc: BaseException) -> HubError | None:
    """The one-line HubError for an exception of ``hf_hub_download``, or None for one it does not know."""
    hub = _hub(ref.uri)
    from huggingface_hub import errors

    if isinstance(exc, errors.GatedRepoError):
        if hub.get_token() is None:
            return HubError(f"{ref.uri}: {ref.repo_id} is a gated repository and no Hugging Face token is set: "
                            f"request access on {ref.model_page}, then run `hf auth login` or set HF_TOKEN")
        return HubError(f"{ref.uri}: the Hugging Face token in use has no access to the gated repository "
                        f"{ref.repo_id}: request access on {ref.model_page} (approval can take a while), or check "
                        f"which account HF_TOKEN / `hf auth whoami` is")
    if isinstance(exc, errors.RepositoryNotFoundError):
        return HubError(f"{ref.uri}: no repository {ref.repo_id!r} on the hub (or it is private and the token in use "
                        f"cannot see it; set HF_TOKEN or run `hf auth login`)")
    if isinstance(exc, errors.RevisionNotFoundError):
        return HubError(f"{ref.uri}: {ref.repo_id} has no revision {ref.revision!r} (a branch, tag or commit)")
    if isinstance(exc, errors.LocalEntryNotFoundError):  # before EntryNotFoundError: it is one
        if offline():
            return HubError(f"{ref.uri}: not in the hub cache ({_cache_dir()}) and HF_HUB_OFFLINE=1: fetch it once "
                            f"with network access (`vgmvs vggt fetch {ref.uri}`), or point HF_HOME at a cache that "
                            f"holds it")
        return HubError(f"{ref.uri}: the hub cannot be reached and the file is not in the cache ({_cache_dir()}): "
                        f"check the network (or a proxy), or fetch it where there is one (`vgmvs vggt fetch "
                        f"{ref.uri}`) and copy the cache")
    if isinstance(exc, errors.EntryNotFoundError):
        return HubError(_no_such_file(ref))
    if isinstance(exc, errors.OfflineModeIsEnabled):
        return HubError(f"{ref.uri}: HF_HUB_OFFLINE=1 and the file is not in the hub cache ({_cache_dir()})")
    return None


def resolve(uri: str) -> Path:
    """The local path of an ``hf://`` checkpoint: from the hub cache, downloading it (with a progress bar) when it
    is missing and the hub may be used. Raises HubError with one line for what a user can fix."""
    ref = parse_hub_uri(uri)
    if not ref.filename.endswith(CHECKPOINT_SUFFIXES):
        raise HubError(f"{uri}: {ref.filename!r} is not a checkpoint file ({', '.join(CHECKPOINT_SUFFIXES)})")
    hub = _hub(uri)
    try:
        path = hub.hf_hub_download(ref.repo_id, ref.filename, revision=ref.revision, local_files_only=offline())
    except Exception as exc:
        err = explain(ref, exc)
        if err is None:
            raise
        raise err from None
    return Path(path)


def local_checkpoint(checkpoint: str | os.PathLike) -> Path:
    """A local path for ``checkpoint``: an ``hf://`` URI resolved through the hub cache, anything else as is."""
    return resolve(checkpoint) if is_hub_uri(checkpoint) else Path(checkpoint)


def published(path_or_uri: str | os.PathLike) -> PublishedCheckpoint | None:
    """The published checkpoint whose file name this is (a hub cache keeps the file name), else None."""
    name = parse_hub_uri(path_or_uri).filename if is_hub_uri(path_or_uri) else str(path_or_uri)
    return PUBLISHED.get(Path(name).name)
