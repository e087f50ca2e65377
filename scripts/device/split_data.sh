#!/bin/bash
# Split a run's data/ into two halves of < 64 MiB each (runs/device_a, runs/device_b), hard links, so that two
# back-to-back `device` calls can carry it: the first carries device_a, the second device_b and trains
# (scripts/device/pairs_narrow.sh puts the halves back together there). docs/training_on_a_gpu.md.
#   bash scripts/device/split_data.sh runs/pairs_narrow
set -euo pipefail
RUN=${1:?usage: split_data.sh RUN_FOLDER}
rm -rf runs/device_a runs/device_b
n=0
while IFS= read -r -d '' f; do
  rel=${f#"$RUN"/}
  half=runs/device_$([ $((n % 2)) -eq 0 ] && echo a || echo b)
  mkdir -p "$half/$(dirname "$rel")"
  ln "$f" "$half/$rel"
  n=$((n + 1))
done < <(find "$RUN/data" -type f -print0 | sort -z)
du -sh runs/device_a runs/device_b
