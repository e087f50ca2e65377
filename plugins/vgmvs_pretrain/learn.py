"""``vgmvs learn RUN_CONFIG --out DIR``: the stand-in learns a new scene (or a new target in a known scene).

It composes the project's own steps, each skipped when its output is already in DIR (so an interrupted run, rerun
with ``--resume``, continues where it stopped; rendering, the spiral and the training resume inside a step too):

1. **anchor** — the view at the run's target the model is trained against, ``DIR/anchors/<name>.{png,json}``
   (``vgmvs vggt anchor``, ``vgmvs_vggt/anchor_record.py``);
2. **views** — the training and held-out views about the target, ``DIR/data/<set>/<name>/``: rendered by the
   free-camera rig in simulation (``vgmvs pretrain scene-data``), recorded by the arm on a real cell
   (``cell_views.py``, behind the safety layer);
3. **spiral** — the paper's spiral around the target for the metric adapter, ``DIR/spiral/`` (``vgmvs collect``);
4. **train** — ``vgmvs pretrain scene-train`` of ``DIR/pretrain.yaml`` (the recipe with the task, the input size and
   the budget filled in, ``learn_recipe.py``) into DIR: ``DIR/model.safetensors``, its logs and held-out curve;
5. **fit** — the Sim(3) adapter on the spiral with the new model, anchored (``vgmvs adapt``), ``DIR/sim3.json``;

then ``DIR/run.yaml`` (the run config with the new estimator, anchored, and adapter) and ``DIR/MODEL_CARD.md``. The
robot's steps come first, so on a cell the arm is done before the computer's long steps start. Each step's wall
and CPU time (this process and its children, ``resource.getrusage``) add up over the runs in ``DIR/learn.json``.
"""

from __future__ import annotations

import contextlib
import copy
import json
import re
import resource
import shlex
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
_MODEL_FIELDS = {"checkpoint", "camera_head", "preset", "allow_random_weights", "seed", "anchored", "anchor"}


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


# ---------------------------------------------------------------------------------------------------- the run
class Learn:
    """One ``vgmvs learn`` run; the constructor checks every input (one-line ConfigError) before anything runs."""

    def __init__(self, args: LearnArgs) -> None:
        from vgmvs.config import COMPONENT_SECTIONS, apply_overrides, load_yaml, parse_run_config
        from vgmvs.plugins import default_registry
        from vgmvs.resources import find_config, resolve_config_paths
        from vgmvs_pretrain.learn_recipe import load_recipe, pretrain_config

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
        # the budget check before anything moves (the input size is only known once the anchor is recorded)
        pretrain_config(self.recipe, task=self.name, run_config=str(self.out / "source.yaml"),
                        budget_min=args.budget_min, cell=self.cell, init=self.init, source=str(self.recipe_path))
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
        before = json.loads(path.read_text()).get("settings", {})
        diff = [k for k in settings if before.get(k) != settings[k]]
        if diff:
            command = json.loads(path.read_text()).get("command")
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
        return est

    def _write_yaml(self, name: str, data: dict[str, Any], head: str) -> Path:
        path = self.out / name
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

    def pretrain(self):
        """DIR/pretrain.yaml written from the recipe, read back as the StandInConfig that trains."""
        from vgmvs_pretrain.config import load_stand_in_config
        from vgmvs_pretrain.learn_recipe import pretrain_config

        data = pretrain_config(self.recipe, task=self.name, run_config=str(self.out / "source.yaml"),
                               budget_min=self.args.budget_min, cell=self.cell, init=self.init,
                               model_hw=self.input_hw(), source=str(self.recipe_path))
        path = self._write_yaml("pretrain.yaml", data, "`vgmvs pretrain scene-train` config of "
                                f"`{self.args.command()}` (recipe {self.recipe_path})")
        return load_stand_in_config(path)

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
        return [
            Step("anchor", f"the view at the target, {self._anchor_json()}", self._anchor_json().is_file,
                 self.make_anchor),
            Step("views", f"training and held-out views, {views}, {self.out / 'data'}", self.views_done,
                 self.make_views),
            Step("spiral", f"the paper's spiral for the metric adapter, {self.out / 'spiral'}", self.spiral_done,
                 self.make_spiral),
            Step("train", f"the stand-in trained from {self.init}, {self.out / 'model.safetensors'}",
                 self.model_done, self.make_model),
            Step("fit", f"Sim(3) on the spiral with the new model, anchored, {self.out / 'sim3.json'}",
                 self.fit_done, self.make_fit),
        ]

    def make_anchor(self) -> None:
        from vgmvs_vggt.anchor_record import record_anchor

        path = record_anchor(self.source_config(), self.out / "anchors", self.name)
        print(f"wrote {path}")

    def _view_sets(self):
        from vgmvs_pretrain.learn_recipe import view_sets

        return view_sets(self.pretrain())

    def views_done(self) -> bool:
        from vgmvs_pretrain.scene_data import shard_file

        if not self._anchor_json().is_file():
            return False
        data = self.out / "data"
        return all((data / s / self.name / "reference.npz").is_file()
                   and all(shard_file(data / s / self.name, k).is_file() for k in range(n))
                   for s, (_, n) in self._view_sets().items())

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

    def model_done(self) -> bool:
        from vgmvs.resources import safetensors_problem

        weights = self.out / "model.safetensors"  # scene-train writes summary.json after the weights are complete
        return (self.out / "summary.json").is_file() and weights.is_file() and safetensors_problem(weights) is None

    def make_model(self) -> None:
        from vgmvs_pretrain.learn_card import curve_table
        from vgmvs_pretrain.scene_train import train

        train(self.pretrain(), self.out / "data", self.out, progress=self.args.progress)
        print("held-out curve (eval_log.jsonl):\n" + curve_table(self.out / "eval_log.jsonl"))

    def fit_done(self) -> bool:
        from vgmvs.outputs import read_json_document

        try:
            read_json_document(self.out / "sim3.json", "vgmvs-sim3/1", "sim3 file")
        except (ConfigError, OSError):  # missing, or cut short while being written
            return False
        return True

    def make_fit(self) -> None:
        import argparse

        from vgmvs.commands.adapt import cmd_adapt

        est = self.estimator(str((self.out / "model.safetensors").resolve()), anchored=True)
        cmd_adapt(argparse.Namespace(config=self.recipe.adapt, dataset=str(self.out / "spiral"),
                                     out=str(self.out / "sim3.json"), overrides=[f"estimator={json.dumps(est)}"],
                                     work=None, no_resume=False))

    # ------------------------------------------------------------------------------------------- outputs
    def write_outputs(self) -> Path:
        """DIR/run.yaml (paths relative to DIR, so the folder moves as one) and DIR/MODEL_CARD.md."""
        from vgmvs_pretrain.learn_card import write_card

        data = {**copy.deepcopy(self.run_data), "estimator": self.estimator("model.safetensors", anchored=True),
                "adapter": {"type": "sim3", "path": "sim3.json"}}
        run_yaml = self._write_yaml("run.yaml", data, f"made by `{self.args.command()}`: servo with "
                                    f"`vgmvs run {self.out / 'run.yaml'}`")
        write_card(self.out, name=self.name, command=self.args.command(), run_config=self.args.config,
                   recipe=self.recipe_path, init=self.init, cell=self.cell)
        return run_yaml

    def __call__(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        self.log.save()
        self.source_config()
        where = "a real cell: the arm records the views" if self.cell else "simulation: the views are rendered"
        print(f"learn {self.name} ({where}), budget {self.args.budget_min:g} min, into {self.out}")
        run_steps(self.steps(), self.log)
        run_yaml = self.write_outputs()
        print(f"wrote {run_yaml}, {self.out / 'MODEL_CARD.md'}")
        print(f"servo with it: vgmvs run {run_yaml}")
        return run_yaml


def learn(args: LearnArgs) -> int:
    """The command: 0 when DIR holds the model, anchor, adapter, run config and card; LearnStopped's code, a robot
    error's (vgmvs/exit_codes.py) otherwise. Bad input raises ConfigError (exit 2); Ctrl-C raises KeyboardInterrupt."""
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
