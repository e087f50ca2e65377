"""Which command makes a missing file: the `artifacts.yaml` manifest at the project root."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

MANIFEST = "artifacts.yaml"


def _manifest_path(start: Path) -> Path | None:
    for folder in (start, *start.parents):
        if (folder / MANIFEST).is_file():
            return folder / MANIFEST
    return None


def hint_for(message: str, start: Path | None = None) -> str | None:
    """The ``made_by`` command of the first manifest entry whose path occurs in ``message``, with {scene} filled."""
    manifest = _manifest_path((start or Path.cwd()).resolve())
    if manifest is None:
        return None
    # a manifest path counts where it starts a path: at a word boundary of the message or under the project root
    # (``runs/x/data/val/...`` is not the manifest's ``data/{scene}``)
    start_of_path = rf"(?:^|(?<=[\s'\"`(])|(?<={re.escape(str(manifest.parent))}/))"
    for entry in yaml.safe_load(manifest.read_text()) or []:
        pattern = re.escape(entry["path"]).replace(r"\{scene\}", r"(?P<scene>[A-Za-z0-9_\-]+)")
        match = re.search(start_of_path + pattern, message)
        if match:
            return entry["made_by"].format(**match.groupdict())
    return None
