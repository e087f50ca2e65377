"""The recipe of ``vgmvs learn`` (``configs/learn/target.yaml``) and its translation into a scene-train config.

The recipe holds every number of the command: the view sets and the training (``pretrain``, a ``vgmvs pretrain
scene-train`` config less what the command fills in), the metric adapter's spiral and fit, the estimates of the
steps that are not training, and what changes on a real cell. :func:`pretrain_config` makes the scene-train config of
one run: the task is the run config, the input size the run's estimator's, and the training budget ``--budget-min``
less the other steps' estimate. Pydantic only: no torch or pybullet here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from vgmvs.bench.config import deep_merge as merged  # mappings key by key, anything else replaced
from vgmvs.config import ConfigError, format_validation_error

# what learn sets in the scene-train config; a recipe that sets them would be overwritten without a word
FILLED_IN = (("data", "tasks"), ("data", "model_hw"), ("train", "time_budget_min"))


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Estimate(_Strict):
    """Wall minutes of the steps other than training (what the budget must leave them)."""

    render_views_per_s: float = Field(gt=0)  # rendered views per second on `workers` processes
    anchor_min: float = Field(ge=0)
    spiral_min: float = Field(ge=0)
    fit_min: float = Field(ge=0)


class CellEstimate(_Strict):
    s_per_view: float = Field(gt=0)  # seconds per recorded view on the cell (move, settle, capture)
    spiral_min: float = Field(ge=0)  # the spiral on the cell: its sweep in real time, the moves around it


class CellRecipe(_Strict):
    """What changes on a real cell, where the arm records the views (``cell_views.py``)."""

    pretrain: dict[str, Any]  # merged over the recipe's pretrain (a mapping merges key by key)
    settle_s: float = Field(ge=0)  # wait after a move before the exposure (s)
    max_draws_per_view: int = Field(ge=1)  # a shard stops drawing after this many draws per view it needs
    spiral: dict[str, Any]  # merged over the recipe's spiral
    capture: dict[str, Any]  # merged over the recipe's capture
    estimate: CellEstimate


class LearnRecipe(_Strict):
    """``configs/learn/target.yaml``; every field is required, so no number of the command hides in the code."""

    pretrain: dict[str, Any]  # validated as a StandInConfig once the command's fields are filled in
    workers: int = Field(ge=1)
    estimator: dict[str, Any]  # the output run's estimator when the run config has no vggt_omega one
    spiral: dict[str, Any]  # vgmvs.collect.SpiralConfig fields
    capture: dict[str, Any]  # vgmvs.collect.CaptureConfig fields
    adapt: str  # the `vgmvs adapt` config of the metric adapter (a file or a bundled name)
    estimate: Estimate
    cell: CellRecipe


def load_recipe(path: Path, overrides: list[str]) -> LearnRecipe:
    """The recipe file with ``--set recipe.KEY=VALUE`` overrides (given without the ``recipe.`` prefix); its
    input paths (the start weights) resolved from the recipe's folder, the current directory or the bundled data."""
    from vgmvs.config import apply_overrides, load_yaml
    from vgmvs.resources import resolve_config_paths

    data = resolve_config_paths(apply_overrides(load_yaml(path), overrides), path.parent, ("pretrain", "cell"))
    try:
        recipe = LearnRecipe.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(str(path), "", err)) from None
    for section, key in FILLED_IN:
        if key in (recipe.pretrain.get(section) or {}):
            raise ConfigError(f"{path}: pretrain.{section}.{key}: vgmvs learn sets it (the run config, the estimator's "
                              "input size, --budget-min less the other steps); remove it from the recipe")
    return recipe


def stand_in_config(recipe: LearnRecipe, cell: bool, extra: dict[str, Any], source: str):
    """The recipe's pretrain section (with the cell's values over it on a cell) and ``extra`` as a StandInConfig."""
    from vgmvs_pretrain.config import StandInConfig

    data = recipe.pretrain if not cell else merged(recipe.pretrain, recipe.cell.pretrain)
    data = merged(data, extra)
    try:
        cfg = StandInConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, "pretrain", err)) from None
    if cell and cfg.train.p_rotation > 0:  # RotationViews warps a wide render of the reference: none on a cell
        raise ConfigError(f"{source}: cell.pretrain.train.p_rotation: {cfg.train.p_rotation:g}; a real cell has no "
                          "wide render of the reference for synthetic rotations, set it to 0")
    if cell and cfg.references is not None:
        raise ConfigError(f"{source}: pretrain.references: reference sets are rendered; a real cell records the "
                          "target's own views only")
    return cfg


def view_sets(cfg) -> dict[str, tuple[Any, int]]:
    """Every view set of a StandInConfig the command makes: name -> (SceneDataConfig, shards); ``val`` is the
    held-out set (its seed is offset as scene-train offsets it)."""
    from vgmvs_pretrain.cli import VAL_SEED_OFFSET

    sets = {"train": (cfg.data, cfg.data.shards_per_task),
            "val": (cfg.data.model_copy(update={"seed": cfg.data.seed + VAL_SEED_OFFSET,
                                                "shards_per_task": cfg.val_shards_per_task}),
                    cfg.val_shards_per_task)}
    for name, extra in cfg.extra_data.items():
        sets[name] = (extra, extra.shards_per_task)
    return sets


def n_views(cfg) -> int:
    return sum(data.views_per_shard * shards for data, shards in view_sets(cfg).values())


def other_steps_min(recipe: LearnRecipe, cfg, cell: bool) -> dict[str, float]:
    """The estimated wall minutes of every step but training."""
    views = n_views(cfg)
    per_view_s = recipe.cell.estimate.s_per_view if cell else 1.0 / recipe.estimate.render_views_per_s
    e = recipe.estimate
    spiral = recipe.cell.estimate.spiral_min if cell else e.spiral_min
    return {"views": views * per_view_s / 60.0, "anchor": e.anchor_min, "spiral": spiral, "fit": e.fit_min}


def pretrain_config(recipe: LearnRecipe, *, task: str, run_config: str, budget_min: float, cell: bool,
                    init: str | None = None, model_hw: tuple[int, int] | None = None,
                    source: str = "<recipe>") -> dict[str, Any]:
    """The scene-train config (a dict, as DIR/pretrain.yaml holds it) of one ``vgmvs learn`` run.

    ``task``: the view sets' folder name; ``run_config``: the run YAML whose scene and robot make the views;
    ``model_hw``: the estimator's input size (None keeps the recipe's default, for the budget check before the
    anchor is recorded). ConfigError when the budget does not leave the training any time."""
    fill: dict[str, Any] = {"data": {"tasks": {task: run_config}}, "train": {}}
    if model_hw is not None:
        fill["data"]["model_hw"] = list(model_hw)
    if init is not None:
        fill["train"]["init"] = init
    cfg = stand_in_config(recipe, cell, fill, source)
    others = other_steps_min(recipe, cfg, cell)
    train_min = budget_min - sum(others.values())
    if train_min <= 0:
        parts = ", ".join(f"{k} {v:.1f}" for k, v in others.items())
        raise ConfigError(f"--budget-min {budget_min:g}: not above the other steps' estimate "
                          f"({sum(others.values()):.1f} min: {parts}; {source}: estimate); raise the budget or record "
                          "fewer views")
    fill["train"]["time_budget_min"] = round(train_min, 4)
    return stand_in_config(recipe, cell, fill, source).model_dump(mode="json")
