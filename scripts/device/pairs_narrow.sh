#!/bin/bash
# The narrow pair-reading run (models/vggt_omega_small_scenes/MODEL_CARD.md, History, items 19-21:
# RAM insertion, 64 training references) on the GPU
# machine the `device` tool lends, as one short call. It runs THERE, from the repository root, on data rendered
# HERE (that machine has no pybullet); docs/training_on_a_gpu.md gives the steps before and after the call.
#
#   MINUTES  training budget (default 8: the whole cosine and ε schedule is fitted into it)
#   DEVICE   cuda (default) or cpu (a rehearsal on this machine)
#   BATCH    pairs per step (default 24, the recipe's; a larger batch needs its own lr)
#   OUT      where the logs and the model are copied (the tool sets it; default runs/pairs_narrow_gpu_out)
#   RUN      the run folder, its data/ rendered here (default runs/pairs_narrow; a rerun resumes it)
set -euo pipefail
MINUTES=${MINUTES:-8}
DEVICE=${DEVICE:-cuda}
BATCH=${BATCH:-24}
OUT=${OUT:-runs/pairs_narrow_gpu_out}
RUN=${RUN:-runs/pairs_narrow}
SITE=${SITE:-/tmp/vgmvs-site}
export PYTHONUNBUFFERED=1

# the packages that image lacks travel as wheels in .whl/; vgmvs itself is installed from this tree (no index,
# no dependencies: torch, numpy, scipy, opencv, safetensors, pluggy, tqdm and pyyaml are there)
# (a machine that has them, as this one in a rehearsal, installs nothing)
export PYTHONPATH="$SITE${PYTHONPATH:+:$PYTHONPATH}"
python3 -c "import pydantic" 2>/dev/null ||
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --target "$SITE" .whl/*.whl
python3 -c "import vgmvs" 2>/dev/null ||
  python3 -m pip install -q --no-index --no-deps --no-build-isolation --no-cache-dir --target "$SITE" .
python3 -c "import torch; print('torch', torch.__version__, 'cuda', torch.cuda.is_available(),
      torch.cuda.get_device_name(0) if torch.cuda.is_available() else '')"
for half in runs/device_a runs/device_b; do  # the two halves of a data/ too large for one call (split_data.sh)
  if [ -d "$half/data" ]; then mkdir -p "$RUN" && cp -al "$half/data" "$RUN/" && rm -rf "$half"; fi
done
test -d "$RUN/data/references" || { echo "no $RUN/data: render it here first (docs/training_on_a_gpu.md)"; exit 2; }

mkdir -p "$OUT"
python3 -m vgmvs.cli pretrain scene-train configs/pretrain/vggt_omega_small_pairs.yaml --out "$RUN" \
  --set "data.tasks={ram_insertion: configs/ram_insertion.yaml}" --set references.shards_per_task=64 \
  --set references.spread.p_other_part=0 --set "references.spread.standoff=[0.8, 1.5]" \
  --set references.spread.yaw_deg=40 --set references.spread.tilt_deg=8 --set references.p_moved=0 \
  --set train.device="$DEVICE" --set train.time_budget_min="$MINUTES" --set train.batch_size="$BATCH" \
  --set train.eval_minutes=2 --set train.checkpoint_minutes=2 --workers 1 2>&1 | tr '\r' '\n' \
  | grep --line-buffered -v '^stand-in: ' | tee "$OUT/train.log"  # the progress bar's redraws left out
for f in eval_log.jsonl train_log.csv summary.json model.safetensors; do cp "$RUN/$f" "$OUT/"; done
echo "done: $(ls "$OUT")"
