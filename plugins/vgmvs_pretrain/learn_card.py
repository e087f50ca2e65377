"""``DIR/MODEL_CARD.md`` of a ``vgmvs learn`` run, written from what the run left in DIR.

It reads ``learn.json`` (the command, the settings, each step's wall and CPU time), ``views.json`` (the views made,
and on a cell the drawn views refused), ``pretrain.yaml`` (the view sets), each stage's folder (``work/<stage>/``: its
``pretrain.yaml``, ``summary.json`` and ``eval_log.jsonl``, the training and its held-out curve), each round's
``collect_log.jsonl`` (its on-loop starts), the adapters' files and the anchor. Nothing is measured here.
"""

from __future__ import annotations

import datetime
import hashlib
import json
from pathlib import Path

import yaml


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def eval_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def curve_table(path: Path) -> str:
    """The held-out curve of ``eval_log.jsonl`` as a markdown table (as ``vgmvs pretrain scene-curve`` prints it,
    shorter): one row per evaluation."""
    by_step = {r["step"]: r for r in eval_rows(path) if "t_err_mm_median" in r}  # the final one repeats the last
    rows = [by_step[k] for k in sorted(by_step)]
    if not rows:
        return "(no evaluation logged)"
    t_bins, r_bins = rows[0]["t_bins_mm"], rows[0]["r_bins_deg"]
    t_head = " / ".join(f"{a:g}-{b:g}" for a, b in zip(t_bins[:-1], t_bins[1:]))
    r_head = " / ".join(f"{a:g}-{b:g}" for a, b in zip(r_bins[:-1], r_bins[1:]))
    epe = "epe_px_median" in rows[0]  # the correspondences objective: the end-point error, the poses by PnP
    lines = [("| step | train min | EPE median / p90 (px) " if epe else "| step | train min ")
             + f"| median e_t (mm) | median e_R (deg) | rel. t error ({t_head} mm) | rel. R error ({r_head} deg) |",
             "|---|---|---|---|---|---|" + ("---|" if epe else "")]
    for r in rows:
        t = " / ".join(f"{v:.2f}" for v in r["t_rel_by_bin"])
        q = " / ".join(f"{v:.2f}" for v in r["r_rel_by_bin"])
        e = f" {r['epe_px_median']:.2f} / {r['epe_px_p90']:.2f} |" if epe else ""
        lines.append(f"| {r['step']} | {r['minutes']:.1f} |{e} {r['t_err_mm_median']:.2f} | "
                     f"{r['r_err_deg_median']:.2f} | {t} | {q} |")
    return "\n".join(lines)


def _views_section(out: Path, cell: bool) -> list[str]:
    pretrain = yaml.safe_load((out / "pretrain.yaml").read_text()) if (out / "pretrain.yaml").is_file() else {}
    data = pretrain.get("data", {})
    lines = []
    if data:
        sets = [("train", data.get("shards_per_task"), data.get("views_per_shard"), data.get("seed")),
                ("val (held out)", pretrain.get("val_shards_per_task"), data.get("views_per_shard"),
                 f"{data.get('seed')} + 1 000 003")]
        sets += [(name, x.get("shards_per_task"), x.get("views_per_shard"), x.get("seed"))
                 for name, x in (pretrain.get("extra_data") or {}).items()]
        lines += [f"- `{name}`: {n} shards x {v} views (seed {seed})" for name, n, v, seed in sets]
        lines.append(f"- model input {data.get('model_hw', ['?', '?'])[0]}x{data.get('model_hw', ['?', '?'])[1]} "
                     "(the run estimator's resize of the camera image)")
    made = json.loads((out / "views.json").read_text()) if (out / "views.json").is_file() else []
    if cell:
        recorded = sum(m.get("recorded", 0) for m in made)
        refused: dict[str, int] = {}
        for m in made:
            for k, v in m.get("refused_by_reason", {}).items():
                refused[k] = refused.get(k, 0) + v
        lines.append(f"- recorded by the arm behind the run config's safety limits: {recorded} views; "
                     f"{sum(refused.values())} drawn views refused and redrawn, never clamped "
                     f"({', '.join(f'{k}: {v}' for k, v in refused.items()) or 'none'})")
        lines.append("- labels: the TCP pose at exposure (forward kinematics) x the calibrated mount T_e_c; scale "
                     "from the camera's depth when it had one, else from the standoff to the look-at point; no tool "
                     "mask; no synthetic pure rotations (cell_views.py)")
    else:
        rendered = {k: v.get("views", 0) for m in made for k, v in m.items()}
        lines.append("- rendered by the free-camera rig with the run config's robot camera (true mount), "
                     f"{sum(rendered.values())} views in this folder's runs")
    return lines


def _times_section(log: dict, order: list[str]) -> list[str]:
    steps = log.get("steps", {})
    lines = ["| step | wall min | CPU min | runs |", "|---|---|---|---|"]
    wall = cpu = 0.0
    for name in order:
        s = steps.get(name)
        if s is None:
            continue
        wall, cpu = wall + s["wall_s"], cpu + s["cpu_s"]
        lines.append(f"| {name} | {s['wall_s'] / 60:.1f} | {s['cpu_s'] / 60:.1f} | {s['runs']} |")
    lines.append(f"| all | {wall / 60:.1f} | {cpu / 60:.1f} | |")
    return lines


def _read_yaml(path: Path) -> dict:
    return yaml.safe_load(path.read_text()) if path.is_file() else {}


def _read_json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def _onloop_line(out: Path, view_set: str, name: str) -> str:
    """A round's on-loop views as its collect log has them (one row a start, logged when a run's starts end)."""
    path = out / "data" / view_set / name / "collect_log.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []
    ended: dict[str, int] = {}
    for r in rows:
        ended[r["ended"]] = ended.get(r["ended"], 0) + 1
    return (f"- on-loop views `data/{view_set}/` (`vgmvs pretrain scene-dagger`, driven by the previous stage's "
            f"weights): {len(rows)} starts logged, {sum(r['views'] for r in rows)} views; ended: "
            + (", ".join(f"{k} {v}" for k, v in ended.items()) or "none logged"))


def _stage_section(out: Path, log: dict, stage: str, folder: Path, view_set: str | None, name: str) -> list[str]:
    """One training stage: what it trained on and from, its minutes (planned, trained, wall and CPU of its
    step), and its held-out curve."""
    cfg = _read_yaml(out / "pretrain.yaml" if view_set is None else folder / "pretrain.yaml")
    train = cfg.get("train", {})
    summary = _read_json(folder / "summary.json")
    step = log.get("steps", {}).get("train" if view_set is None else f"{stage}.train", {})
    weights = train.get("view_weights") or {}
    sets = ", ".join(f"`{v}` ({weights[v]:g} of the draws)" if v in weights else f"`{v}`"
                     for v in cfg.get("extra_views", [])) or "none"
    rel = folder.relative_to(out) if folder.is_relative_to(out) else folder
    lines = [f"### `{stage}`" + ("" if view_set is None else f" (on-loop round `{view_set}`)"), ""]
    if view_set is not None:
        lines.append(_onloop_line(out, view_set, name))
    if train.get("objective") == "correspondences":
        what = (f"- objective correspondences (the aggregator and a correspondence head; the camera head not "
                f"trained): lr {train.get('lr')}, head lr {train.get('head_lr')}, batch {train.get('batch_size')}, "
                f"flow ε {train.get('eps_flow_px')} px annealed over {train.get('anneal_fraction')}, cross-entropy "
                f"weight {train.get('ce_weight')}, p_identity {train.get('p_identity')}, p_rotation "
                f"{train.get('p_rotation')}, seed {train.get('seed')}")
    else:
        what = (f"- lr {train.get('lr')}, batch {train.get('batch_size')}, ε {train.get('eps_point_mm')} mm and "
                f"{train.get('eps_rot_deg')}° annealed over {train.get('anneal_fraction')}, p_rotation "
                f"{train.get('p_rotation')}, seed {train.get('seed')}")
    lines += [
        f"- trained from `{train.get('init')}` into `{rel}/`, on-loop sets {sets}",
        what,
        f"- minutes: {train.get('time_budget_min', float('nan')):.1f} planned (optimiser steps), "
        + (f"{summary['train_minutes']:.1f} trained" if "train_minutes" in summary else "? trained")
        + (f", {step['wall_s'] / 60:.1f} wall / {step['cpu_s'] / 60:.1f} CPU for the step (evaluations included)"
           if step else "")
        + f"; {summary.get('steps', '?')} steps, {summary.get('pairs_seen', '?')} pairs",
        "",
        "Held-out curve (`eval_log.jsonl`: the held-out views, relative errors by true-magnitude bin):",
        "",
        curve_table(folder / "eval_log.jsonl"),
        "",
    ]
    return lines


def _adapter_line(out: Path, name: str, file: str, kind: str, run_file: str) -> str:
    """One metric adapter: its file, what it holds, and the run config that servoes with it."""
    path = out / file
    what = f"- `{name}` ({kind}): `{file}`, fitted on the paper's spiral (`spiral/`) with this model, anchored"
    if path.suffix == ".json" and path.is_file():
        doc = json.loads(path.read_text())
        if "s" in doc:
            what += f": s = {doc['s']:.6g}"
    elif path.suffix == ".safetensors" and path.is_file():
        from vgmvs_adapters.finetune import read_artifact_meta

        try:
            val = read_artifact_meta(path).get("val", {})
        except Exception:  # noqa: BLE001 - another adapter's safetensors: the card only names it
            val = {}
        if val.get("val_t_mm_median") is not None:
            what += (f"; held-out spiral pairs: {val['val_t_mm_median']:.3f} mm / "
                     f"{val.get('val_R_deg_median') or float('nan'):.3f}° (median)")
    return what + f"; servo with it: `vgmvs run {out / run_file}`"


def _anchor_line(out: Path, name: str) -> str:
    doc = _read_json(out / "anchors" / f"{name}.json")
    with_ = [f"{what} `anchors/{doc[key]}`" for key, what in (("depth", "depth"), ("tool_mask", "tool mask"))
             if doc.get(key)]
    return (f"- anchor: `anchors/{name}.json` (the run's view at the target"
            + (f", with its {' and '.join(with_)}" if with_ else "")
            + f"; `estimator: {{anchored: true, anchor: {name}}}`)")


def _no_adapters(reading: str, spiral: bool) -> list[str]:
    """The metric-adapter section of a recipe that fits none: why, and what was not made."""
    why = ("the reading is metric (`reading: correspondences`: PnP on the anchor's depth)"
           if reading == "correspondences" else "the recipe has none (`adapters: {}`)")
    return [f"- none fitted: {why}; `run.yaml` has no adapter section",
            "- " + ("the paper's spiral was recorded (`spiral/`) but nothing was fitted on it" if spiral else
                    "no spiral recorded (the recipe's `spiral: null`): the steps `spiral` and `fit.*` were skipped")]


def write_card(out: Path, *, name: str, command: str, run_config: str, recipe: Path, init: str, cell: bool,
               stages: list[tuple[str, Path, str | None]], skipped_rounds: list[str], steps: list[str],
               adapters: dict[str, tuple[str, str, str]], reading: str = "camera_head", spiral: bool = True) -> Path:
    """``stages``: (step name, folder, the round's view set or None for the first stage), in order; ``adapters``:
    name -> (file in DIR, adapter type, its run config in DIR), empty for a recipe that fits none; ``steps``: the
    step names, in order; ``reading``: the run estimator's (camera_head or correspondences); ``spiral``: the recipe
    recorded one."""
    log = json.loads((out / "learn.json").read_text())
    init_path = Path(init)
    run_adapter = next((n for n, (_, _, f) in adapters.items() if f == "run.yaml"), None)
    skipped = ([f"- on-loop rounds skipped ({', '.join(skipped_rounds)}): a real cell has no free camera to drive; "
                "the first stage took the whole training budget", ""] if skipped_rounds else [])
    servo = (f"- `run.yaml` servoes with the `{run_adapter}` adapter: `vgmvs run {out / 'run.yaml'}`"
             if run_adapter is not None else
             f"- `run.yaml` servoes with the model's own reading (`reading: {reading}`), no adapter: "
             f"`vgmvs run {out / 'run.yaml'}`")
    lines = [
        f"# `{out.name}` — the stand-in trained for `{name}` by `vgmvs learn`",
        "",
        f"**Specific to this {'target on this cell' if cell else 'scene and target'}.** It was trained on views of "
        f"`{name}` only, and forgetting (how it still servoes in the scenes its start model knew) was not measured: "
        "use it for this target, and the start model elsewhere.",
        "",
        "## How it was made",
        "",
        f"- command: `{command}` ({datetime.datetime.now(datetime.timezone.utc).date().isoformat()})",
        f"- run config: `{run_config}` (as read: `source.yaml`); recipe: `{recipe}` (sha256 {sha256(recipe)[:12]})",
        f"- trained from: `{init}`" + (f" (sha256 {sha256(init_path)[:12]})" if init_path.is_file() else ""),
        f"- {len(stages)} training stage(s), `vgmvs pretrain scene-train` each: the first on the views, then "
        f"{len(stages) - 1} on-loop round(s); the model (`model.safetensors`) is the last stage's "
        f"(`{stages[-1][1].relative_to(out) if stages[-1][1].is_relative_to(out) else stages[-1][1]}/`)",
        _anchor_line(out, name),
        servo,
        "",
        "## Views",
        "",
        *_views_section(out, cell),
        "",
        "## Training stages (minutes, held-out curve)",
        "",
        *skipped,
        *[line for stage, folder, view_set in stages
          for line in _stage_section(out, log, stage, folder, view_set, name)],
        "## Metric adapters",
        "",
        *([_adapter_line(out, n, file, kind, run_file) for n, (file, kind, run_file) in adapters.items()]
          or _no_adapters(reading, spiral)),
        "",
        "## Time of each step (wall and CPU: this process and its children, summed over the runs)",
        "",
        *_times_section(log, steps),
        "",
    ]
    path = out / "MODEL_CARD.md"
    path.write_text("\n".join(lines))
    return path
