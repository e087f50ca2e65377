"""``vgmvs adapt CONFIG --dataset DIR --out FILE``: fit a metric adapter on a collected dataset.

CONFIG is YAML with an ``estimator`` section and an ``adapter`` section (a run config works too: its other
sections are ignored), plus optionally ``T_e_c`` (4x4, the calibrated hand–eye, or the YAML file
``vgmvs calibrate hand-eye`` wrote; default: the dataset's).

* ``adapter.type: sim3`` runs the estimator on (reference, image) pairs and writes the fitted JSON file.
* ``adapter.type: finetune`` trains the camera head and the hand–eye and writes the artifact; the same command
  runs under ``torchrun --nproc_per_node N`` for data-parallel training, and resumes an interrupted run.

Adapters that train (rather than fit in one pass) implement ``run_training(...)``; the others implement
``MetricAdapter.fit`` and ``save``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vgmvs.config import COMPONENT_SECTIONS, ComponentSection, ConfigError, apply_overrides, load_yaml

_RUN_SECTIONS = set(COMPONENT_SECTIONS) | {"loop", "trial", "record"}


def _section(data: dict[str, Any], name: str, source: str) -> ComponentSection:
    raw = data.get(name)
    if not isinstance(raw, dict) or "type" not in raw:
        raise ConfigError(f"{source}: {name}: a section with a 'type' is required (got {raw!r})")
    return ComponentSection.model_validate(raw)


def cmd_adapt(args: argparse.Namespace) -> int:
    import numpy as np

    from vgmvs import se3
    from vgmvs.config import resolve_component
    from vgmvs.dataset import SceneDataset
    from vgmvs.plugins import default_registry
    from vgmvs.resources import check_input_files, find_config, resolve_config_paths

    path = find_config(args.config)  # a file, or a bundled config name such as adapt/sim3_vggt_omega_small
    source = str(path)
    data = resolve_config_paths(apply_overrides(load_yaml(path), args.overrides), path.parent, COMPONENT_SECTIONS)
    check_input_files(data, source, COMPONENT_SECTIONS)
    unknown = sorted(set(data) - _RUN_SECTIONS - {"T_e_c"})
    if unknown:
        raise ConfigError(f"{source}: unknown top-level section(s) {unknown}; an adapt config has estimator, "
                          "adapter and optionally T_e_c")
    registry = default_registry()
    est = resolve_component("estimator", _section(data, "estimator", source), registry, source)
    adapter_section = _section(data, "adapter", source)
    ad = resolve_component("adapter", adapter_section, registry, source)
    if "path" in type(ad.config).model_fields:
        ad.config = ad.config.model_copy(update={"path": None})  # fitting: do not load a previous result
    dataset = SceneDataset(args.dataset)
    if len(dataset) == 0:
        raise ConfigError(f"{args.dataset}: the dataset has no images")
    if isinstance(data.get("T_e_c"), str):  # a `vgmvs calibrate hand-eye` result
        from vgmvs.calibration.procedure import load_hand_eye
        from vgmvs.resources import resolve_input_path

        T_e_c = load_hand_eye(resolve_input_path(data["T_e_c"], path.parent), f"{source}: T_e_c")
    else:
        T_e_c = se3.check_pose(np.asarray(data["T_e_c"], dtype=np.float64), "T_e_c") if "T_e_c" in data \
            else dataset.T_e_c
    provenance = {
        "estimator": {"type": est.entry.name, **est.config.model_dump(mode="json")},
        "adapter_config": {"type": ad.entry.name, **ad.config.model_dump(mode="json")},
        "command": " ".join(sys.argv),
        "config_file": str(path.resolve()),
    }
    adapter = ad.entry.cls(ad.config)
    out = Path(args.out)
    if hasattr(adapter, "run_training"):
        summary = adapter.run_training(
            estimator_entry=est.entry, estimator_config=est.config, dataset=dataset, T_e_c=T_e_c, out=out,
            resume=not args.no_resume, work_dir=args.work, provenance=provenance)
        if summary is not None:
            print(summary)
        return 0
    estimator = est.entry.cls(est.config)
    try:
        adapter.fit(estimator, dataset, T_e_c)
    except ValueError as exc:
        if type(exc).__name__ == "DegenerateDataError":  # the data cannot determine the fit: bad input
            raise ConfigError(f"{args.dataset}: {exc}") from None
        raise
    finally:
        estimator.close()
    adapter.provenance = provenance
    adapter.save(out)
    summary = getattr(adapter, "summary", None)
    print(summary() if callable(summary) else f"wrote {out}")
    return 0


def _add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="adapt config (YAML with estimator and adapter sections), or a bundled config's "
                   "name (adapt/sim3_vggt_omega_small)")
    p.add_argument("--dataset", required=True, help="dataset folder written by `vgmvs collect`")
    p.add_argument("--out", required=True, help="output file: sim3 JSON, or the fine-tuned .safetensors artifact")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config field, e.g. --set adapter.train.epochs=5 (repeatable)")
    p.add_argument("--work", default=None, help="finetune: folder for checkpoints and logs (default: OUT + '.work')")
    p.add_argument("--no-resume", action="store_true", help="finetune: start over even if a checkpoint exists")
    p.set_defaults(func=cmd_adapt)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("adapt", help="fit a metric adapter (sim3) or fine-tune the camera head (finetune)")
    _add_args(p)


def main(argv: list[str] | None = None) -> int:
    """``python -m vgmvs.commands.adapt CONFIG ...``: the same command without the other subcommands
    (``torchrun ... -m vgmvs.commands.adapt`` or ``torchrun ... -m vgmvs.cli adapt`` both work)."""
    parser = argparse.ArgumentParser(prog="vgmvs adapt", description=__doc__.split("\n")[0], allow_abbrev=False)
    _add_args(parser)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
