"""The recipe of ``vgmvs learn`` (``configs/learn/target.yaml``) and its translation into scene-train configs.

The recipe holds every number of the command: the view sets and the first training (``pretrain``, a ``vgmvs
pretrain scene-train`` config less what the command fills in), the on-loop rounds after it (``rounds``), the metric
adapters' spiral and fits, the estimates of the steps that are not training, and what changes on a real cell.
A recipe whose reading is metric (``configs/learn/correspondences.yaml``: ``train.objective: correspondences``,
``estimator.reading: correspondences``, PnP on the anchor's depth) fits no adapter and records no spiral
(``adapters: {}``, ``run_adapter: null``, ``spiral: null``).
:func:`pretrain_config` makes the first stage's scene-train config of one run (the task is the run config, the input
size the run's estimator's, the budget its share of ``--budget-min`` less the other steps' estimate) and
:func:`round_config` each round's from it. Pydantic only: no torch or pybullet here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from vgmvs.bench.config import deep_merge as merged  # mappings key by key, anything else replaced
from vgmvs.config import ConfigError, format_validation_error

# what learn sets in the scene-train config; a recipe that sets them would be overwritten without a word
FILLED_IN = (("data", "tasks"), ("data", "model_hw"), ("train", "time_budget_min"))
# what learn sets in a round's training: the previous stage's weights, its budget share, the on-loop sets' weights
ROUND_FILLED_IN = ("init", "time_budget_min", "view_weights")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Estimate(_Strict):
    """Wall minutes of the steps other than training (what the budget must leave them)."""

    render_views_per_s: float = Field(gt=0)  # rendered views per second on `workers` processes
    s_per_start: float = Field(gt=0)  # seconds per on-loop start (a free-camera loop and its renders), `workers`
    anchor_min: float = Field(ge=0)
    spiral_min: float = Field(ge=0)  # counted only when the recipe records a spiral
    adapter_min: dict[str, float]  # each metric adapter's fit (or fine-tune), by its name in `adapters`

    @field_validator("adapter_min")
    @classmethod
    def _minutes(cls, value: dict[str, float]) -> dict[str, float]:
        bad = [k for k, v in value.items() if not v >= 0]
        if bad:
            raise ValueError(f"{', '.join(bad)}: minutes must be >= 0")
        return value


class Round(_Strict):
    """One on-loop round (DAgger, ``dagger.py``): free-camera loops driven by the latest stage's weights, their
    visited states rendered and labelled into ``DIR/data/<name>/``, then a training stage from those weights on
    every view set so far, each on-loop set drawn with its ``view_weight``."""

    name: str = Field(pattern=r"^[A-Za-z0-9_-]+$")  # the view set's folder (scene-train's extra_views)
    shards: int = Field(ge=1)
    starts_per_shard: int = Field(ge=1)
    seed: int  # the starts' seed (never a benchmark seed)
    kind_probs: tuple[float, float, float]  # shares of near / small / large starts
    view_weight: float = Field(gt=0, lt=1)  # this set's share of the view draws in this and every later round
    budget_share: float = Field(gt=0, lt=1)  # this round's share of the training budget
    train: dict[str, Any]  # scene-train `train` fields over the first stage's, e.g. {lr: 1.5e-4, seed: 7}

    @field_validator("kind_probs")
    @classmethod
    def _shares(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if min(value) < 0 or abs(sum(value) - 1.0) > 1e-6:
            raise ValueError(f"{list(value)}: shares of near / small / large starts must be >= 0 and sum to 1")
        return value

    @field_validator("train")
    @classmethod
    def _not_filled_in(cls, value: dict[str, Any]) -> dict[str, Any]:
        for key in ROUND_FILLED_IN:
            if key in value:
                raise ValueError(f"{key}: vgmvs learn sets it (the previous stage's weights, budget_share, "
                                 "view_weight); remove it")
        return value


class Adapter(_Strict):
    """One metric adapter fitted on the spiral with the final model: its ``vgmvs adapt`` config, its output file
    in DIR, and ``--set`` overrides of that config (``key.path: value``)."""

    config: str  # a file or a bundled name (adapt/sim3_vggt_omega_small)
    file: str = Field(pattern=r"^[A-Za-z0-9_.-]+\.(json|safetensors)$")  # in DIR: sim3.json, finetune.safetensors
    overrides: dict[str, Any]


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
    rounds: list[Round]  # on-loop rounds after the first training, in order (simulation only)
    spiral: dict[str, Any] | None  # vgmvs.collect.SpiralConfig fields; null: no spiral (a recipe without adapters)
    capture: dict[str, Any] | None  # vgmvs.collect.CaptureConfig fields of the spiral (null without one)
    adapters: dict[str, Adapter]  # each its own step, in this order; {}: none (a metric reading)
    run_adapter: str | None  # the adapter of DIR/run.yaml (each other one gets DIR/run_<name>.yaml); null: none
    estimate: Estimate
    cell: CellRecipe

    @property
    def reading(self) -> str:
        """How the output run's estimator reads a view (``estimator.reading``): camera_head or correspondences."""
        return str(self.estimator.get("reading", "camera_head"))

    @model_validator(mode="after")
    def _consistent(self) -> LearnRecipe:
        names = [r.name for r in self.rounds]
        if len(set(names)) < len(names):
            raise ValueError(f"rounds: names {names} repeat; each round's view set needs its own folder")
        taken = {"train", "val", *(self.pretrain.get("extra_data") or {})} & set(names)
        if taken:
            raise ValueError(f"rounds: {', '.join(sorted(taken))} is already a view set of pretrain; name the "
                             "round another way")
        if sum(r.budget_share for r in self.rounds) >= 1:
            raise ValueError("rounds: the budget_share values sum to 1 or more; leave the first training a share")
        objective = (self.pretrain.get("train") or {}).get("objective", "pose")
        if (objective == "correspondences") != (self.reading == "correspondences"):
            raise ValueError(f"estimator.reading {self.reading!r} and pretrain.train.objective {objective!r}: a model "
                             "trained for correspondences is read by them (reading: correspondences), any other by "
                             "its camera head; set both or neither")
        if self.reading == "correspondences" and self.adapters:
            raise ValueError(f"adapters: {', '.join(self.adapters)}: the correspondences reading is metric (PnP on "
                             "the anchor's depth); set adapters: {} and run_adapter: null")
        if not self.adapters:
            if self.run_adapter is not None:
                raise ValueError(f"run_adapter: {self.run_adapter!r} but the recipe fits no adapter; set it to null")
        elif self.run_adapter not in self.adapters:
            raise ValueError(f"run_adapter: {self.run_adapter!r} is not one of adapters "
                             f"({', '.join(self.adapters)})")
        if self.adapters and self.spiral is None:
            raise ValueError("spiral: null, but the adapters are fitted on the spiral; set spiral and capture, or "
                             "adapters: {}")
        if self.spiral is not None and self.capture is None:
            raise ValueError("capture: null; the spiral's capture settings are needed to record it")
        files = [a.file for a in self.adapters.values()]
        if len(set(files)) < len(files):
            raise ValueError(f"adapters: files {files} repeat; each adapter writes its own")
        missing = [k for k in self.adapters if k not in self.estimate.adapter_min]
        if missing:
            raise ValueError(f"estimate.adapter_min: no minutes for adapter(s) {', '.join(missing)}")
        return self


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


def active_rounds(recipe: LearnRecipe, cell: bool) -> list[Round]:
    """The rounds a run makes: none on a real cell, where there is no free camera for the on-loop views (the
    command says so and gives the first stage the whole training budget)."""
    return [] if cell else list(recipe.rounds)


def other_steps_min(recipe: LearnRecipe, cfg, cell: bool) -> dict[str, float]:
    """The estimated wall minutes of every step but training; each adapter under its name (the spiral and the
    adapters only where the recipe has them)."""
    views = n_views(cfg)
    per_view_s = recipe.cell.estimate.s_per_view if cell else 1.0 / recipe.estimate.render_views_per_s
    e = recipe.estimate
    starts = sum(r.shards * r.starts_per_shard for r in active_rounds(recipe, cell))
    spiral = {} if recipe.spiral is None else {"spiral": recipe.cell.estimate.spiral_min if cell else e.spiral_min}
    return {"views": views * per_view_s / 60.0, "on-loop views": starts * e.s_per_start / 60.0,
            "anchor": e.anchor_min, **spiral, **{k: e.adapter_min[k] for k in recipe.adapters}}


def stage_minutes(recipe: LearnRecipe, cfg, budget_min: float, cell: bool, source: str) -> list[float]:
    """The training budget of each stage, the first and then each round: what the other steps' estimate leaves
    of ``budget_min``, split by the rounds' ``budget_share`` (the first stage takes the rest). ConfigError when the
    budget leaves the training no time."""
    others = other_steps_min(recipe, cfg, cell)
    train_min = budget_min - sum(others.values())
    if train_min <= 0:
        parts = ", ".join(f"{k} {v:.1f}" for k, v in others.items())
        raise ConfigError(f"--budget-min {budget_min:g}: not above the other steps' estimate "
                          f"({sum(others.values()):.1f} min: {parts}; {source}: estimate); raise the budget or record "
                          "fewer views")
    rounds = active_rounds(recipe, cell)
    first = train_min * (1.0 - sum(r.budget_share for r in rounds))
    return [round(first, 4), *(round(train_min * r.budget_share, 4) for r in rounds)]


def pretrain_config(recipe: LearnRecipe, *, task: str, run_config: str, budget_min: float, cell: bool,
                    init: str | None = None, model_hw: tuple[int, int] | None = None,
                    source: str = "<recipe>") -> dict[str, Any]:
    """The first stage's scene-train config (a dict, as DIR/pretrain.yaml holds it) of one ``vgmvs learn`` run.

    ``task``: the view sets' folder name; ``run_config``: the run YAML whose scene and robot make the views;
    ``model_hw``: the estimator's input size (None keeps the recipe's default, for the budget check before the
    anchor is recorded). ConfigError when the budget does not leave the training any time."""
    fill: dict[str, Any] = {"data": {"tasks": {task: run_config}}, "train": {}}
    if model_hw is not None:
        fill["data"]["model_hw"] = list(model_hw)
    if init is not None:
        fill["train"]["init"] = init
    cfg = stand_in_config(recipe, cell, fill, source)
    fill["train"]["time_budget_min"] = stage_minutes(recipe, cfg, budget_min, cell, source)[0]
    return stand_in_config(recipe, cell, fill, source).model_dump(mode="json")


def stage_configs(recipe: LearnRecipe, *, task: str, run_config: str, budget_min: float, cell: bool, init: str,
                  round_inits: list[str], model_hw: tuple[int, int] | None = None,
                  source: str = "<recipe>") -> list[dict[str, Any]]:
    """The scene-train config of every stage: the first (:func:`pretrain_config`), then each active round's
    (:func:`round_config`), round k started from ``round_inits[k]`` (the previous stage's weights)."""
    from vgmvs_pretrain.config import StandInConfig

    first = pretrain_config(recipe, task=task, run_config=run_config, budget_min=budget_min, cell=cell, init=init,
                            model_hw=model_hw, source=source)
    minutes = stage_minutes(recipe, StandInConfig.model_validate(first), budget_min, cell, source)
    rounds = active_rounds(recipe, cell)
    return [first, *(round_config(first, rounds, k, init=round_inits[k], minutes=minutes[k + 1], source=source)
                     for k in range(len(rounds)))]


def adapter_types(recipe: LearnRecipe, source: str) -> dict[str, str]:
    """Each adapter's component type (``adapter.type`` of its ``vgmvs adapt`` config with its overrides), the
    ``type`` of its run config's adapter section; ConfigError when a config is missing or has none."""
    from vgmvs.config import apply_overrides, load_yaml
    from vgmvs.resources import find_config

    types = {}
    for name, adapter in recipe.adapters.items():
        try:
            path = find_config(adapter.config)
        except ConfigError as exc:
            raise ConfigError(f"{source}: adapters.{name}.config: {exc}") from None
        sets = [f"{k}={json.dumps(v)}" for k, v in adapter.overrides.items()]
        kind = (apply_overrides(load_yaml(path), sets).get("adapter") or {}).get("type")
        if not isinstance(kind, str):
            raise ConfigError(f"{source}: adapters.{name}.config: {path} has no adapter.type; point it at a "
                              "`vgmvs adapt` config")
        types[name] = kind
    return types


def round_config(first: dict[str, Any], rounds: list[Round], k: int, *, init: str, minutes: float,
                 source: str = "<recipe>") -> dict[str, Any]:
    """Round ``k``'s (0-based) scene-train config, from the first stage's (``first``, as DIR/pretrain.yaml holds
    it): the same view sets plus the on-loop sets of rounds 0..k, each drawn with its ``view_weight``, the round's
    ``train`` fields over the first stage's, started from ``init`` (the previous stage's weights) for ``minutes``."""
    from vgmvs_pretrain.config import StandInConfig

    upto = rounds[:k + 1]
    train = merged(first["train"], rounds[k].train)
    train.update(init=init, time_budget_min=minutes,
                 view_weights={**first["train"].get("view_weights", {}), **{r.name: r.view_weight for r in upto}})
    data = {**first, "extra_views": [*first.get("extra_views", []), *(r.name for r in upto)], "train": train}
    try:
        return StandInConfig.model_validate(data).model_dump(mode="json")
    except ValidationError as err:
        raise ConfigError(format_validation_error(source, f"rounds[{k}]", err)) from None
