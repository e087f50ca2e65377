#!/bin/bash
# The simulator tick of an earlier commit and of this tree, timed at the same time on one core each, then with the
# cores swapped (docs/simulation.md, "Before and after"). Needs two cores and the project's venv active.
#   scripts/tick_before_after.sh COMMIT [OUT] [TICKS]      e.g.  scripts/tick_before_after.sh b9c2e15^ runs/tick_ab 90
set -euo pipefail
commit=${1:?usage: scripts/tick_before_after.sh COMMIT [OUT] [TICKS]}
root=$(cd "$(dirname "$0")/.." && pwd)
out=$(realpath -m "${2:-runs/tick_ab}")
ticks=${3:-90}
before=$(mktemp -d)/before
git -C "$root" worktree add -q --detach "$before" "$commit"
trap 'git -C "$root" worktree remove --force "$before"' EXIT
mkdir -p "$out"
for scene in ram_insertion cable_insertion; do
  for round in 1 2; do
    if [ "$round" = 1 ]; then core_b=0; core_a=1; else core_b=1; core_a=0; fi
    args=(--scene "$scene" --sizes 240x320 480x640 --renderers tiny egl --ticks "$ticks" --json)
    # PYTHONPATH puts the earlier tree ahead of the editable install of this one
    (cd "$before" && PYTHONPATH="$before:$before/plugins" taskset -c $core_b \
       python -m vgmvs_pybullet.bench_tick "${args[@]}" > "$out/before_${scene}_$round.json") &
    (cd "$root" && taskset -c $core_a python -m vgmvs_pybullet.bench_tick "${args[@]}" > "$out/after_${scene}_$round.json") &
    wait
  done
done
echo "wrote $out/{before,after}_<scene>_<round>.json (a tree older than the --json fix prints the EGL plugin's lines first)"
