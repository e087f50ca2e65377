"""``DIR/MODEL_CARD.md`` of a ``vgmvs learn`` run, written from what the run left in DIR.

It reads ``learn.json`` (the command, the settings, each step's wall and CPU time), ``views.json`` (the views made,
and on a cell the drawn views refused), ``pretrain.yaml`` (the view sets), ``summary.json`` and ``eval_log.jsonl``
(the training and its held-out curve), ``sim3.json`` (the metric adapter) and the anchor. Nothing is measured here.
"""

from __future__ import annotations

import datetime
import hashlib
import json
from pathlib import Path

import yaml

STEP_ORDER = ("anchor", "views", "spiral", "train", "fit")


def _sha256(path: Path) -> str:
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
    lines = [f"| step | train min | median e_t (mm) | median e_R (deg) | rel. t error ({t_head} mm) "
             f"| rel. R error ({r_head} deg) |", "|---|---|---|---|---|---|"]
    for r in rows:
        t = " / ".join(f"{v:.2f}" for v in r["t_rel_by_bin"])
        q = " / ".join(f"{v:.2f}" for v in r["r_rel_by_bin"])
        lines.append(f"| {r['step']} | {r['minutes']:.1f} | {r['t_err_mm_median']:.2f} | {r['r_err_deg_median']:.2f} "
                     f"| {t} | {q} |")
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


def _times_section(log: dict) -> list[str]:
    steps = log.get("steps", {})
    lines = ["| step | wall min | CPU min | runs |", "|---|---|---|---|"]
    wall = cpu = 0.0
    for name in STEP_ORDER:
        s = steps.get(name)
        if s is None:
            continue
        wall, cpu = wall + s["wall_s"], cpu + s["cpu_s"]
        lines.append(f"| {name} | {s['wall_s'] / 60:.1f} | {s['cpu_s'] / 60:.1f} | {s['runs']} |")
    lines.append(f"| all | {wall / 60:.1f} | {cpu / 60:.1f} | |")
    return lines


def write_card(out: Path, *, name: str, command: str, run_config: str, recipe: Path, init: str, cell: bool) -> Path:
    log = json.loads((out / "learn.json").read_text())
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
    sim3 = json.loads((out / "sim3.json").read_text()) if (out / "sim3.json").is_file() else {}
    pretrain = yaml.safe_load((out / "pretrain.yaml").read_text()) if (out / "pretrain.yaml").is_file() else {}
    train = pretrain.get("train", {})
    init_path = Path(init)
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
        f"- run config: `{run_config}` (as read: `source.yaml`); recipe: `{recipe}` (sha256 {_sha256(recipe)[:12]})",
        f"- trained from: `{init}`" + (f" (sha256 {_sha256(init_path)[:12]})" if init_path.is_file() else ""),
        f"- training: `vgmvs pretrain scene-train pretrain.yaml --out .` — lr {train.get('lr')}, batch "
        f"{train.get('batch_size')}, ε {train.get('eps_point_mm')} mm and {train.get('eps_rot_deg')}° annealed over "
        f"{train.get('anneal_fraction')} of {train.get('time_budget_min')} min, p_rotation {train.get('p_rotation')}; "
        f"{summary.get('steps', '?')} steps, {summary.get('pairs_seen', '?')} pairs",
        f"- anchor: `anchors/{name}.json` (the run's view at the target; "
        f"`estimator: {{anchored: true, anchor: {name}}}`)",
        "- metric adapter: `sim3.json`, Sim(3) fitted on the paper's spiral (`spiral/`, `collect.yaml`) with this "
        "model, anchored" + (f": s = {sim3['s']:.6g}" if "s" in sim3 else ""),
        f"- servo with it: `vgmvs run {out / 'run.yaml'}`",
        "",
        "## Views",
        "",
        *_views_section(out, cell),
        "",
        "## Time of each step (wall and CPU: this process and its children, summed over the runs)",
        "",
        *_times_section(log),
        "",
        "## Held-out curve (`eval_log.jsonl`: the held-out views, relative errors by true-magnitude bin)",
        "",
        curve_table(out / "eval_log.jsonl"),
        "",
    ]
    path = out / "MODEL_CARD.md"
    path.write_text("\n".join(lines))
    return path
