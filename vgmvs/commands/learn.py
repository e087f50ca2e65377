"""``vgmvs learn RUN_CONFIG --out DIR``: the stand-in learns a new scene (or a new target in a known scene).

Beside ``vgmvs teach`` (a target) and ``vgmvs collect`` (the spiral around it), ``learn`` makes the model for it: the
anchor at the run's target, views about it (rendered in simulation, recorded by the arm behind the safety layer on
a real cell), the stand-in trained on them from the shipped model, then the recipe's on-loop rounds (simulation
only: views the model's own loop visits, and a training stage on them), all within ``--budget-min``, the recipe's
metric adapters (Sim(3), the fine-tune) fitted on the spiral, and ``DIR/run.yaml`` to servo with. The work is the
pretrain plugin's (``vgmvs_pretrain/learn.py``); every number is in the recipe (``configs/learn/target.yaml``).
``docs/new_scene.md`` walks through it.
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    from vgmvs.exit_codes import BAD_INPUT, DONE, FAULT, INTERRUPTED, NOT_CONVERGED

    p = subparsers.add_parser(
        "learn", help="train the stand-in for a new scene or target: views, model, on-loop rounds, anchor, "
                      "metric adapters, run configs (resumable)",
        description="Make a model for the run config's scene and target: record the anchor at the target, render "
                    "(simulation) or record with the arm (a real cell, behind the safety limits) views about it, "
                    "train the stand-in on them from the shipped model, then (simulation only) each on-loop round "
                    "of the recipe: views of free-camera loops the latest model drives, and a training stage on "
                    "them, all within the budget; record the paper's spiral, fit each of the recipe's metric "
                    "adapters (Sim(3), the fine-tune) on it with the new model, and write DIR/run.yaml (the "
                    "recipe's run_adapter), DIR/run_<adapter>.yaml for the others and DIR/MODEL_CARD.md. "
                    "See docs/new_scene.md.",
        epilog=f"exit codes: {DONE} the model and its run config written, {NOT_CONVERGED} the spiral ended early "
               f"(the arm lost it, a simulated arm's refusal) or the safety limits refused nearly every drawn view, "
               f"{FAULT} a safety stop or robot error (the arm was stopped), {BAD_INPUT} bad config or arguments "
               f"(nothing moved), {INTERRUPTED} interrupted (Ctrl-C); what was made is kept: rerun with --resume to "
               "continue")
    p.add_argument("config", help="run config whose scene, robot (its camera and mount), safety limits and loop to "
                   "use, or a bundled config's name (peg_board_oracle); on a cell: scene: {type: taught, ...}")
    p.add_argument("--out", required=True, help="the model folder: model.safetensors, anchors/, sim3.json, "
                   "finetune.safetensors, run.yaml, run_sim3.yaml, MODEL_CARD.md, and the views, spiral and stages "
                   "(work/) that made them")
    p.add_argument("--budget-min", type=float, default=60.0,
                   help="wall minutes of the whole command; the training gets what the recipe's estimate of the "
                        "other steps leaves (default: 60)")
    p.add_argument("--init", default=None, metavar="MODEL_DIR_OR_SAFETENSORS",
                   help="the model to start from (default: the recipe's, the shipped stand-in)")
    p.add_argument("--recipe", default="learn/target", help="the recipe: view counts, sampler and training settings, "
                   "estimates (default: configs/learn/target.yaml)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run config field (--set robot.camera.width=640) or, prefixed with recipe., a "
                        "recipe field (--set recipe.pretrain.train.lr=1e-4); repeatable")
    p.add_argument("--resume", action="store_true", help="continue the learn run in --out, skipping finished steps")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_learn)


def cmd_learn(args: argparse.Namespace) -> int:
    from vgmvs.config import ConfigError
    from vgmvs.exit_codes import INTERRUPTED

    try:
        from vgmvs_pretrain.learn import LearnArgs, learn
    except ImportError as exc:  # the pretrain plugin (torch) is what does the work
        raise ConfigError(f"vgmvs learn needs the vgmvs_pretrain plugin and torch ({exc}); `vgmvs plugins` shows "
                          "load failures") from None
    largs = LearnArgs(config=args.config, out=args.out, budget_min=args.budget_min, recipe=args.recipe,
                      init=args.init, overrides=list(args.overrides), resume=args.resume,
                      progress=not args.no_progress)
    try:
        return learn(largs)
    except KeyboardInterrupt:
        print(f"\ninterrupted; what was made is kept. Continue with: {largs.command()} --resume", file=sys.stderr)
        return INTERRUPTED
