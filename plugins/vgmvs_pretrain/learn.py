"""``vgmvs learn RUN_CONFIG --out DIR``: the stand-in learns a new scene (or a new target in a known scene).

It composes the project's own steps, each skipped when its output is already in DIR (so an interrupted run, rerun
with ``--resume``, continues where it stopped; rendering, the spiral and the training resume inside a step too):

1. **anchor** — the view at the run's target the model is trained against, ``DIR/anchors/<name>.{png,json}``
   (``vgmvs vggt anchor``, ``vgmvs_vggt/anchor_record.py``);
2. **views** — the training and held-out views about the target, ``DIR/data/<set>/<name>/``: rendered by the
   free-camera rig in simulation (``vgmvs pretrain scene-data``), recorded by the arm on a real cell
   (``cell_views.py``, behind the safety layer);
   with ``reading: correspondences`` (simulation), **anchor.tool_mask** — the anchor's tool mask from the views'
   reference (``DIR/data/train/<name>/reference.npz``), so the correspondence reading leaves the fingers out;
3. **spiral** — the paper's spiral around the target for the metric adapters, ``DIR/spiral/`` (``vgmvs collect``;
   a recipe without adapters has ``spiral: null`` and no such step);
4. **train** — the first stage, ``vgmvs pretrain scene-train`` of ``DIR/pretrain.yaml`` (the recipe with the task,
   the input size and the budget filled in, ``learn_recipe.py``) into ``DIR/work/train/``;
5. **round_k.views**, **round_k.train** for each of the recipe's on-loop rounds (simulation only) — free-camera
   loops driven by the previous stage's weights (``vgmvs pretrain scene-dagger``, ``dagger.py``) into
   ``DIR/data/<round name>/<name>/``, then a stage from those weights on every view set so far into
   ``DIR/work/round_k/``;
6. **model** — the last stage's weights copied to ``DIR/model.safetensors``, beside the anchor;
7. **fit.<adapter>** for each of the recipe's adapters — ``vgmvs adapt`` on the spiral with the model, anchored
   (``DIR/sim3.json``, ``DIR/finetune.safetensors``);

then ``DIR/run.yaml`` (the run config with the new estimator, anchored, and the recipe's ``run_adapter``; no adapter
section for a metric reading, ``adapters: {}``), ``DIR/run_<adapter>.yaml`` for each other adapter, and
``DIR/MODEL_CARD.md``. The robot's steps come first, so on a
cell the arm is done before the computer's long steps start. Each step's wall and CPU time (this process and its
children, ``resource.getrusage``) add up over the runs in ``DIR/learn.json``.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import json
import re
import resource
import shlex
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from vgmvs.config import ConfigError

LOG_FORMAT = "vgmvs-learn/1"
# estimator options that belong to the run config's own model, not to the one learn trains
_MODEL_FIELDS = {"checkpoint", "camera_head", "preset", "allow_random_weights", "seed", "anchored", "anchor",
                 "reading"}


class LearnStopped(Exception):
    """A step ended without its output (a safety stop, a robot error, a spiral cut short): ``code`` is the
    command's exit code, ``str()`` its one-line reason."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class LearnArgs:
    config: str  # the run config (a file or a bundled name)
    out: str
    budget_min: float  # wall minutes of the whole command
    recipe: str = "learn/target"
    init: str | None = None  # start weights: a model folder or a .safetensors file (None: the recipe's)
    overrides: list[str] = field(default_factory=list)  # --set: run config fields, recipe.* for the recipe
    resume: bool = False
    progress: bool = True

    def command(self) -> str:
        """The command line that makes (and continues) this run."""
        words = ["vgmvs", "learn", self.config, "--out", self.out, "--budget-min", f"{self.budget_min:g}"]
        if self.recipe != LearnArgs.recipe:
            words += ["--recipe", self.recipe]
        if self.init is not None:
            words += ["--init", self.init]
        for item in self.overrides:
            words += ["--set", item]
        return shlex.join(words)


# ---------------------------------------------------------------------------------------------------- timing
def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its children that have ended (the rendering workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


class LearnLog:
    """``DIR/learn.json``: the settings a run was started with and each step's wall / CPU seconds, summed over
    the runs that worked on it (an interrupted step's time counts too)."""

    def __init__(self, path: Path, settings: dict[str, Any], command: str) -> None:
        self.path = path
        self.doc = json.loads(path.read_text()) if path.exists() else {
            "format": LOG_FORMAT, "settings": settings, "command": command, "steps": {}}

    def save(self) -> None:
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.doc, indent=2) + "\n")
        tmp.replace(self.path)

    @contextlib.contextmanager
    def timed(self, name: str):
        wall0, cpu0 = time.perf_counter(), cpu_seconds()
        try:
            yield
        finally:
            entry = self.doc["steps"].setdefault(name, {"wall_s": 0.0, "cpu_s": 0.0, "runs": 0})
            entry["wall_s"] += time.perf_counter() - wall0
            entry["cpu_s"] += cpu_seconds() - cpu0
            entry["runs"] += 1
            self.save()


@dataclass
class Step:
    name: str
    title: str  # what the step makes, for the progress lines
    done: Callable[[], bool]  # its output is there
    run: Callable[[], None]


def run_steps(steps: list[Step], log: LearnLog, echo: Callable[[str], None] = print) -> None:
    """Run the steps whose output is missing, in order, timing each into ``log``."""
    for i, step in enumerate(steps, 1):
        head = f"[{i}/{len(steps)}] {step.name}: {step.title}"
        if step.done():
            echo(f"{head}: already there, skipped")
            continue
        echo(f"{head} ...")
        with log.timed(step.name):
            step.run()
        if not step.done():
            raise RuntimeError(f"step {step.name} ended without its output ({step.title})")


# ---------------------------------------------------------------------------------------------------- inputs
def _absolute_paths(node: Any) -> Any:
    """Relative paths that exist from the current directory made absolute: DIR's configs live elsewhere."""
    from vgmvs.resources import looks_like_path

    if isinstance(node, dict):
        return {k: _absolute_paths(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_absolute_paths(v) for v in node]
    if isinstance(node, str) and looks_like_path(node) and Path(node).exists():
        return str(Path(node).resolve())
    return node


def _split_overrides(overrides: list[str]) -> tuple[list[str], list[str]]:
    """(run config overrides, recipe overrides without their ``recipe.`` prefix)."""
    run, recipe = [], []
    for item in overrides:
        (recipe if item.startswith("recipe.") else run).append(item.removeprefix("recipe."))
    return run, recipe


def _init_weights(arg: str) -> str:
    """``--init``: a model folder (its model.safetensors) or a weights file, checked complete; absolute path."""
    from vgmvs.resources import resolve_input_path, safetensors_problem

    path = Path(resolve_input_path(arg, None))
    if path.is_dir():
        if not (path / "model.safetensors").is_file():
            raise ConfigError(f"--init {arg}: a model folder without weights (no model.safetensors in it); point "
                              "--init at a model folder or a .safetensors file")
        path = path / "model.safetensors"
    if not path.is_file():
        raise ConfigError(f"--init {arg}: no such model folder or weights file")
    problem = safetensors_problem(path) if path.suffix == ".safetensors" else None
    if problem:
        raise ConfigError(f"--init {arg}: {problem}")
    return str(path.resolve())


def task_name(scene: dict[str, Any]) -> str:
    """The anchor's and the view sets' name: the scene's name, or its file's (a taught target: its folder's)."""
    raw = scene.get("name") or Path(str(scene.get("path") or scene["type"])).name.removesuffix(".yaml")
    return re.sub(r"[^A-Za-z0-9_-]+", "_", str(raw)) or "target"


def renders(run, registry) -> bool:
    """The views are rendered (a simulated robot in a simulated scene), else recorded by the arm."""
    from vgmvs.config import resolve_component

    robot = resolve_component("robot", run.robot, registry, "<run>").entry
    scene = resolve_component("scene", run.scene, registry, "<run>").entry
    return robot.plugin == "pybullet" and scene.plugin == "pybullet"


# ---------------------------------------------------------------------------------------------------- stages
@dataclass
class Stage:
    """One training stage: the first (``train``, on the views) or an on-loop round (``round_<k>``, on the views
    and the on-loop sets of rounds 1..k), trained into its own ``folder`` (DIR/work/<name>/)."""

    name: str
    folder: Path
    round: Any = None  # the recipe's Round; None for the first stage

    @property
    def weights(self) -> Path:
        return self.folder / "model.safetensors"

    def done(self) -> bool:
        from vgmvs.resources import safetensors_problem

        # scene-train writes summary.json after the weights are complete
        return ((self.folder / "summary.json").is_file() and self.weights.is_file()
                and safetensors_problem(self.weights) is None)


def _shards_written(folder: Path, shards: int) -> bool:
    """A view set's folder holds its reference and shards 0..shards-1 (scene_data's layout)."""
    from vgmvs_pretrain.scene_data import shard_file

    return (folder / "reference.npz").is_file() and all(shard_file(folder, k).is_file() for k in range(shards))


def _same_file(a: Path, b: Path) -> bool:
    from vgmvs_pretrain.learn_card import sha256

    return a.is_file() and b.is_file() and a.stat().st_size == b.stat().st_size and sha256(a) == sha256(b)


def adapter_written(path: Path) -> bool:
    """``path`` holds a complete adapter output: a JSON document with its format, or a complete safetensors file
    (an interrupted fit leaves none, or one cut short)."""
    from vgmvs.resources import safetensors_problem

    if not path.is_file():
        return False
    if path.suffix == ".safetensors":
        return safetensors_problem(path) is None
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return False
    return isinstance(doc, dict) and "format" in doc


# ---------------------------------------------------------------------------------------------------- the run
class Learn:
    """One ``vgmvs learn`` run; the constructor checks every input (one-line ConfigError) before anything runs."""

    def __init__(self, args: LearnArgs) -> None:
        from vgmvs.config import COMPONENT_SECTIONS, apply_overrides, load_yaml, parse_run_config
        from vgmvs.plugins import default_registry
        from vgmvs.resources import find_config, resolve_config_paths
        from vgmvs_pretrain.learn_recipe import active_rounds, adapter_types, load_recipe

        self.args = args
        run_overrides, recipe_overrides = _split_overrides(args.overrides)
        try:
            path = find_config(args.config)
        except ConfigError as exc:
            raise ConfigError(f"run config {exc}") from None
        data = resolve_config_paths(apply_overrides(load_yaml(path), run_overrides), path.parent, COMPONENT_SECTIONS)
        self.run_data = _absolute_paths(data)
        self.run = parse_run_config(self.run_data, str(path))
        self.registry = default_registry()
        self.cell = not renders(self.run, self.registry)
        if self.run.scene.type == "taught":  # the cell's usual input: its folder is read before the arm connects
            from vgmvs.taught import load_taught

            load_taught(self.run.scene.options().get("path", ""))
        self.name = task_name(self.run_data["scene"])
        self.recipe_path = find_config(args.recipe)
        self.recipe = load_recipe(self.recipe_path, recipe_overrides)
        if not args.budget_min > 0:
            raise ConfigError(f"--budget-min {args.budget_min:g}: must be a positive number of minutes")
        init = args.init if args.init is not None else (self.recipe.pretrain.get("train") or {}).get("init")
        if init is None:
            raise ConfigError(f"{self.recipe_path}: pretrain.train.init: learn starts from a trained model; set it "
                              "or pass --init MODEL_DIR_OR_SAFETENSORS")
        self.init = _init_weights(str(init))
        self.out = Path(args.out)
        work = self.out / "work"
        self.stages = [Stage("train", work / "train"),
                       *(Stage(f"round_{k}", work / f"round_{k}", r)
                         for k, r in enumerate(active_rounds(self.recipe, self.cell), 1))]
        # a cell has no free camera to drive: its rounds are skipped (said when the run starts, and in the card)
        self.skipped_rounds = [r.name for r in self.recipe.rounds] if self.cell else []
        self.adapter_types = adapter_types(self.recipe, str(self.recipe_path))
        # the budget and every stage's config checked before anything moves (the input size is only known once
        # the anchor is recorded)
        self._stage_configs(model_hw=None)
        settings = {"run_config": self.run_data, "recipe": self.recipe.model_dump(mode="json"),
                    "budget_min": args.budget_min, "init": self.init}
        self._check_out(settings)
        self.log = LearnLog(self.out / "learn.json", settings, args.command())

    def _check_out(self, settings: dict[str, Any]) -> None:
        path = self.out / "learn.json"
        if not path.exists():
            if self.args.resume:
                raise ConfigError(f"--resume: {self.out} holds no learn run (no learn.json); drop --resume to "
                                  "start one")
            return
        if not self.args.resume:
            raise ConfigError(f"{self.out}: holds a learn run already; add --resume to continue it, or choose "
                              "another --out")
        doc = json.loads(path.read_text())
        before = doc.get("settings", {})
        diff = [k for k in settings if before.get(k) != settings[k]]
        if diff:
            command = doc.get("command")
            raise ConfigError(f"--resume: {self.out} was started with other settings ({', '.join(diff)} differ); "
                              f"rerun its own command ({command} --resume) or choose another --out")

    # ------------------------------------------------------------------------------------------- configs
    def estimator(self, checkpoint: str, anchored: bool) -> dict[str, Any]:
        """The output run's estimator: the recipe's, with the run config's own vggt_omega options over it (its
        long_side, threads, symmetric, ...) but none that belong to its model (checkpoint, head, preset, anchor)."""
        own = self.run_data.get("estimator") or {}
        est = copy.deepcopy(self.recipe.estimator)
        if own.get("type") == "vggt_omega":
            est.update({k: copy.deepcopy(v) for k, v in own.items() if k not in _MODEL_FIELDS})
        est.update(checkpoint=checkpoint, anchored=anchored)
        if anchored:
            est["anchor"] = self.name
        else:  # the start model, read plainly by its camera head (source.yaml)
            est.pop("reading", None)
        if est.get("reading") == "correspondences":
            est.pop("symmetric", None)  # the correspondences are read anchor-first only
        return est

    def _write_yaml(self, name: str | Path, data: dict[str, Any], head: str) -> Path:
        path = self.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"# {head}\n" + yaml.safe_dump(data, sort_keys=False))
        return path

    def source_config(self) -> Path:
        """DIR/source.yaml: the run config with the start model's estimator (the anchor's input size; the rig)."""
        data = {**copy.deepcopy(self.run_data), "estimator": self.estimator(self.init, anchored=False)}
        data.pop("adapter", None)
        return self._write_yaml("source.yaml", data, f"the run config of `{self.args.command()}` with the start "
                                "model: what the anchor and the views are made with")

    def input_hw(self) -> tuple[int, int]:
        doc = json.loads(self._anchor_json().read_text())
        return tuple(doc["input_hw"])

    def _stage_configs(self, model_hw: tuple[int, int] | None) -> list[dict[str, Any]]:
        from vgmvs_pretrain.learn_recipe import stage_configs

        return stage_configs(self.recipe, task=self.name, run_config=str(self.out / "source.yaml"),
                             budget_min=self.args.budget_min, cell=self.cell, init=self.init,
                             round_inits=[str(s.weights.resolve()) for s in self.stages[:-1]], model_hw=model_hw,
                             source=str(self.recipe_path))

    def stage_config(self, i: int):
        """Stage ``i``'s scene-train config, written (the first: DIR/pretrain.yaml, whose view sets are the views
        step's; a round: DIR/work/round_<k>/pretrain.yaml) and read back as the StandInConfig that trains."""
        from vgmvs_pretrain.config import load_stand_in_config

        data = self._stage_configs(self.input_hw())[i]
        name = "pretrain.yaml" if i == 0 else self.stages[i].folder.relative_to(self.out) / "pretrain.yaml"
        what = "first stage" if i == 0 else f"{self.stages[i].name} ({self.stages[i].round.name})"
        path = self._write_yaml(name, data, f"`vgmvs pretrain scene-train` config of the {what} of "
                                f"`{self.args.command()}` (recipe {self.recipe_path})")
        return load_stand_in_config(path)

    def pretrain(self):
        """The first stage's config: its view sets are every view set the views step makes."""
        return self.stage_config(0)

    def collect_config(self):
        from vgmvs.collect import parse_collect_config
        from vgmvs_pretrain.learn_recipe import merged

        r = self.recipe
        spiral = merged(r.spiral, r.cell.spiral) if self.cell else dict(r.spiral)
        fps = (self.run_data["robot"].get("camera") or {}).get("fps")
        if self.cell and fps is not None and "camera_fps" not in r.cell.spiral:
            spiral["camera_fps"] = fps  # a real camera delivers frames at its own rate
        capture = {**(merged(r.capture, r.cell.capture) if self.cell else r.capture), "progress": self.args.progress}
        data = {"scene": self.run_data["scene"], "robot": self.run_data["robot"], "spiral": spiral,
                "capture": capture, "safety": self.run_data.get("safety") or {}}
        self._write_yaml("collect.yaml", data, f"the spiral of `{self.args.command()}` (vgmvs collect)")
        return parse_collect_config(data, str(self.out / "collect.yaml"))

    # ------------------------------------------------------------------------------------------- steps
    def _anchor_json(self) -> Path:
        return self.out / "anchors" / f"{self.name}.json"

    def steps(self) -> list[Step]:
        views = "recorded by the arm" if self.cell else "rendered"
        steps = [
            Step("anchor", f"the view at the target, {self._anchor_json()}", self._anchor_json().is_file,
                 self.make_anchor),
            Step("views", f"training and held-out views, {views}, {self.out / 'data'}", self.views_done,
                 self.make_views),
        ]
        if self.recipe.reading == "correspondences" and not self.cell:  # a cell's views have no tool mask
            steps.append(Step("anchor.tool_mask", f"the tool mask of the views' reference in {self._anchor_json()}",
                              self.tool_mask_done, self.add_tool_mask))
        if self.recipe.spiral is not None:
            steps.append(Step("spiral", f"the paper's spiral for the metric adapters, {self.out / 'spiral'}",
                              self.spiral_done, self.make_spiral))
        steps.append(Step("train", f"the stand-in trained from {self.init}, {self.stages[0].folder}",
                          self.stages[0].done, functools.partial(self.train_stage, 0)))
        for i, stage in enumerate(self.stages[1:], 1):
            r = stage.round
            steps += [
                Step(f"{stage.name}.views", f"on-loop views ({r.shards} x {r.starts_per_shard} starts) driven by "
                     f"{self.stages[i - 1].weights}, {self._onloop_dir(r)}", functools.partial(self.onloop_done, r),
                     functools.partial(self.make_onloop_views, i)),
                Step(f"{stage.name}.train", f"trained from {self.stages[i - 1].weights} with {r.name} and the "
                     f"earlier sets, {stage.folder}", stage.done, functools.partial(self.train_stage, i)),
            ]
        steps.append(Step("model", f"the last stage's weights as {self.out / 'model.safetensors'}", self.model_done,
                          self.make_model))
        for name, adapter in self.recipe.adapters.items():
            steps.append(Step(f"fit.{name}", f"{name} ({self.adapter_types[name]}) on the spiral with the model, "
                              f"anchored, {self.out / adapter.file}", functools.partial(self.fit_done, name),
                              functools.partial(self.make_fit, name)))
        return steps

    def make_anchor(self) -> None:
        from vgmvs_vggt.anchor_record import record_anchor

        path = record_anchor(self.source_config(), self.out / "anchors", self.name)
        print(f"wrote {path}")

    def _view_sets(self):
        from vgmvs_pretrain.learn_recipe import view_sets

        return view_sets(self.pretrain())

    def views_done(self) -> bool:
        if not self._anchor_json().is_file():
            return False
        return all(_shards_written(self.out / "data" / s / self.name, n) for s, (_, n) in self._view_sets().items())

    def make_views(self) -> None:
        cfg = self.pretrain()
        if not self.cell:
            from vgmvs_pretrain.cli import stand_in_data

            report = stand_in_data(cfg, self.out / "data", self.recipe.workers, self.args.progress)
            doc = {k: {"views": r["views_rendered"], "seconds": round(r["seconds"], 1)} for k, r in report.items()}
        else:
            doc = self._record_views(cfg)
        views = self.out / "views.json"
        before = json.loads(views.read_text()) if views.exists() else []
        views.write_text(json.dumps([*before, doc], indent=2) + "\n")  # one entry per run that made views

    def _record_views(self, cfg) -> dict:
        from vgmvs.exit_codes import NOT_CONVERGED
        from vgmvs.runner import build_world
        from vgmvs_pretrain.cell_views import ViewsRefused, record_view_sets
        from vgmvs_pretrain.learn_recipe import view_sets

        robot, scene = build_world(self.run.robot, self.run.scene, str(self.out / "source.yaml"), self.registry)
        try:
            report = record_view_sets(robot, scene, self.run.safety, view_sets(cfg), self.name, 0, self.out / "data",
                                      tuple(cfg.data.model_hw), self.recipe.cell.settle_s,
                                      self.recipe.cell.max_draws_per_view, progress=self.args.progress)
        except ViewsRefused as exc:  # the views ended early, as a spiral the arm lost does
            raise LearnStopped(f"views: {exc}", NOT_CONVERGED) from None
        finally:
            robot.close()
        doc = report.to_json()
        print(f"views: {doc['recorded']} recorded, {doc['refused']} drawn views refused "
              f"({', '.join(f'{k}: {v}' for k, v in doc['refused_by_reason'].items()) or 'none'})")
        return doc

    def _reference_tool_mask(self):
        """The views' reference tool mask (model input, True on the tool), or None when it has no tool pixel."""
        import numpy as np

        path = self.out / "data" / "train" / self.name / "reference.npz"
        with np.load(path) as z:
            tool = z["tool_mask"].astype(bool)
        return tool if tool.any() else None

    def tool_mask_done(self) -> bool:
        doc = json.loads(self._anchor_json().read_text()) if self._anchor_json().is_file() else {}
        return doc.get("tool_mask") is not None or self._reference_tool_mask() is None

    def add_tool_mask(self) -> None:
        """The views' reference tool mask (the rig's, at the model input) at the anchor image's resolution
        (nearest: the input is a plain resize of the camera image), written into the anchor."""
        import dataclasses

        from vgmvs_vggt.anchor import read_anchor, write_anchor
        from vgmvs_vggt.correspondence import resize_mask

        anchor = read_anchor(self._anchor_json())
        tool = self._reference_tool_mask()
        write_anchor(self._anchor_json().parent,
                     dataclasses.replace(anchor, tool_mask=resize_mask(tool, anchor.rgb.shape[:2])))
        print(f"{self._anchor_json()}: tool mask of {int(tool.sum())} of {tool.size} input pixels added")

    def spiral_done(self) -> bool:
        meta = self.out / "spiral" / "meta.json"
        return meta.is_file() and json.loads(meta.read_text()).get("status") == "complete"

    def make_spiral(self) -> None:
        from vgmvs.collect import collect
        from vgmvs.exit_codes import collect_exit_code

        summary = collect(self.collect_config(), self.out / "spiral", registry=self.registry,
                          source=str(self.out / "collect.yaml"), extra_meta={"command": self.args.command()})
        print(f"{summary.status}: {summary.n_frames}/{summary.n_planned} frames in {summary.path}")
        if summary.status != "complete":
            raise LearnStopped(f"spiral: {summary.status}", collect_exit_code(summary.status))

    def train_stage(self, i: int) -> None:
        from vgmvs_pretrain.learn_card import curve_table
        from vgmvs_pretrain.scene_train import train

        stage = self.stages[i]
        train(self.stage_config(i), self.out / "data", stage.folder, progress=self.args.progress)
        print(f"{stage.name}: held-out curve ({stage.folder / 'eval_log.jsonl'}):\n"
              + curve_table(stage.folder / "eval_log.jsonl"))

    def _onloop_dir(self, r) -> Path:
        return self.out / "data" / r.name / self.name

    def onloop_done(self, r) -> bool:
        return _shards_written(self._onloop_dir(r), r.shards)

    def make_onloop_views(self, i: int) -> None:
        """Round i's on-loop views (``vgmvs pretrain scene-dagger``): free-camera loops in the run's scene driven
        by the previous stage's weights; the shards already on disk are kept."""
        from vgmvs_pretrain.dagger import collect

        r = self.stages[i].round
        report = collect(str(self.out / "source.yaml"), str(self.stages[i - 1].weights.resolve()),
                         self._onloop_dir(r), r.shards, seed=r.seed, starts_per_shard=r.starts_per_shard,
                         kind_probs=tuple(r.kind_probs), model_hw=self.input_hw(), workers=self.recipe.workers,
                         progress=self.args.progress)
        ended = ", ".join(f"{k}: {v}" for k, v in report["ended"].items())
        print(f"{r.name}: {report['starts']} starts, {report['views']} views in {report['seconds']:.0f} s "
              f"(ended: {ended})")

    def model_done(self) -> bool:
        return _same_file(self.out / "model.safetensors", self.stages[-1].weights)

    def make_model(self) -> None:
        """DIR/model.safetensors: the last stage's weights (beside DIR/anchors/, where the estimator finds the
        anchor), copied whole before it takes the name."""
        tmp = self.out / "model.safetensors.tmp"
        shutil.copyfile(self.stages[-1].weights, tmp)
        tmp.replace(self.out / "model.safetensors")

    def fit_done(self, name: str) -> bool:
        return adapter_written(self.out / self.recipe.adapters[name].file)

    def make_fit(self, name: str) -> None:
        import argparse

        from vgmvs.commands.adapt import cmd_adapt

        adapter = self.recipe.adapters[name]
        est = self.estimator(str((self.out / "model.safetensors").resolve()), anchored=True)
        sets = [f"estimator={json.dumps(est)}", *(f"{k}={json.dumps(v)}" for k, v in adapter.overrides.items())]
        cmd_adapt(argparse.Namespace(config=adapter.config, dataset=str(self.out / "spiral"),
                                     out=str(self.out / adapter.file), overrides=sets,
                                     work=str(self.out / "work" / f"fit_{name}"), no_resume=False))

    # ------------------------------------------------------------------------------------------- outputs
    def run_files(self) -> dict[str, str]:
        """Adapter name -> its run config in DIR: run.yaml for the recipe's run_adapter, run_<name>.yaml else."""
        return {name: "run.yaml" if name == self.recipe.run_adapter else f"run_{name}.yaml"
                for name in self.recipe.adapters}

    def write_outputs(self) -> Path:
        """DIR/run.yaml and DIR/run_<other adapter>.yaml (paths relative to DIR, so the folder moves as one) and
        DIR/MODEL_CARD.md; a recipe without adapters (a metric reading): run.yaml alone, with no adapter section."""
        from vgmvs_pretrain.learn_card import write_card

        if not self.recipe.adapters:
            data = {**copy.deepcopy(self.run_data), "estimator": self.estimator("model.safetensors", anchored=True)}
            data.pop("adapter", None)  # the run config's own adapter was fitted for its own model
            self._write_yaml("run.yaml", data, f"made by `{self.args.command()}` (reading "
                             f"{self.recipe.reading}, no adapter): servo with `vgmvs run {self.out / 'run.yaml'}`")
        for name, file in self.run_files().items():
            data = {**copy.deepcopy(self.run_data), "estimator": self.estimator("model.safetensors", anchored=True),
                    "adapter": {"type": self.adapter_types[name], "path": self.recipe.adapters[name].file}}
            self._write_yaml(file, data, f"made by `{self.args.command()}` (adapter: {name}): servo with "
                             f"`vgmvs run {self.out / file}`")
        write_card(self.out, name=self.name, command=self.args.command(), run_config=self.args.config,
                   recipe=self.recipe_path, init=self.init, cell=self.cell,
                   stages=[(s.name, s.folder, None if s.round is None else s.round.name) for s in self.stages],
                   skipped_rounds=self.skipped_rounds, steps=[s.name for s in self.steps()],
                   adapters={n: (a.file, self.adapter_types[n], self.run_files()[n])
                             for n, a in self.recipe.adapters.items()},
                   reading=self.recipe.reading, spiral=self.recipe.spiral is not None)
        return self.out / "run.yaml"

    def __call__(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        self.log.save()
        self.source_config()
        where = "a real cell: the arm records the views" if self.cell else "simulation: the views are rendered"
        print(f"learn {self.name} ({where}), budget {self.args.budget_min:g} min, into {self.out}")
        if self.skipped_rounds:
            print(f"on-loop rounds skipped ({', '.join(self.skipped_rounds)}): a real cell has no free camera to "
                  "drive; the first training takes the whole training budget")
        run_steps(self.steps(), self.log)
        run_yaml = self.write_outputs()
        others = [f for n, f in self.run_files().items() if f != "run.yaml"]
        print(f"wrote {run_yaml}, {', '.join(str(self.out / f) for f in others)}{', ' if others else ''}"
              f"{self.out / 'MODEL_CARD.md'}")
        print(f"servo with it: vgmvs run {run_yaml}")
        return run_yaml


def learn(args: LearnArgs) -> int:
    """The command: 0 when DIR holds the model, anchor, adapters, run configs and card; LearnStopped's code, a
    robot error's (vgmvs/exit_codes.py) otherwise. Bad input raises ConfigError (exit 2); Ctrl-C raises
    KeyboardInterrupt."""
    from vgmvs.exit_codes import robot_error_code
    from vgmvs.types import RobotError

    runner = Learn(args)
    try:
        runner()
    except LearnStopped as exc:
        print(f"error: {exc}; what was made is kept, continue with: {_resume(args)}", file=sys.stderr)
        return exc.code
    except RobotError as exc:  # the cell's views: a safety stop, a vendor reflex, a lost link (the arm was stopped)
        print(f"error: robot_error: {exc.describe()}; continue with: {_resume(args)}", file=sys.stderr)
        return robot_error_code(exc.reason)
    return 0


def _resume(args: LearnArgs) -> str:
    return f"{args.command()} --resume"
