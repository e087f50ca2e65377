"""Resumable training state: model, optimiser, RNG, step and training time in one atomically written file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def resume(path: Path, model, optimizer, rng: np.random.Generator) -> tuple[int, float]:
    """Load ``path`` into model, optimiser and rng when it exists; return (step, elapsed seconds)."""
    import torch

    if not path.exists():
        return 0, 0.0
    state = torch.load(path, map_location="cpu", weights_only=False)  # our own file: optimiser state and RNG
    model.load_state_dict(state["model"])
    optimizer.load_state_dict(state["optimizer"])
    rng.bit_generator.state = state["rng"]
    print(f"resuming from {path} at step {state['step']} ({state['elapsed_s'] / 60:.1f} min trained)")
    return state["step"], state["elapsed_s"]


def save(path: Path, model, optimizer, rng: np.random.Generator, step: int, elapsed_s: float) -> None:
    """Write the state atomically: an interrupted save never leaves a half-written checkpoint."""
    import torch

    tmp = path.with_suffix(".tmp")
    torch.save({"model": model.state_dict(), "optimizer": optimizer.state_dict(), "rng": rng.bit_generator.state,
                "step": step, "elapsed_s": elapsed_s}, tmp)
    os.replace(tmp, path)


def start_log(path: Path, header: str, step: int) -> None:
    """Open a training run's CSV log at ``step``: the header for a new run; on resume, the rows logged after the
    checkpoint are dropped, because those steps are done again."""
    rows = path.read_text().splitlines()[1:] if path.exists() else []
    path.write_text(header + "".join(r + "\n" for r in rows if int(r.split(",")[0]) <= step))


def start_jsonl_log(path: Path, step: int) -> None:
    """The same for a JSON-lines log whose records carry a ``step``."""
    import json

    if path.exists():
        kept = [line for line in path.read_text().splitlines() if line.strip() and json.loads(line)["step"] <= step]
        path.write_text("".join(line + "\n" for line in kept))


def write_weights(state_dict: dict, out: Path, preset: str, step: int) -> None:
    """A model's weights as a ``.safetensors`` file with official key names and the preset in its metadata."""
    from safetensors.torch import save_file

    save_file({k: v.detach().cpu().contiguous() for k, v in state_dict.items()}, str(out),  # a GPU run's too
              metadata={"preset": preset, "variant": "vggt_omega", "steps": str(step)})


def export_weights(checkpoint: Path, out: Path, preset: str) -> dict:
    """The model of a training checkpoint as a ``.safetensors`` weights file (official key names)."""
    import torch

    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    write_weights(state["model"], out, preset, state["step"])
    return {"step": state["step"], "train_minutes": state["elapsed_s"] / 60.0}
