#!/usr/bin/env bash
# GPU figures for docs/vggt.md: the servo step of vggt_omega_1b at 480x640 (reference cached) in bf16 --
# eager, torch.compile, and torch.compile mode=reduce-overhead (CUDA graphs) -- and the pre-training
# throughput (pairs/s) of vggt_omega_small, all measured with `vgmvs vggt bench` on random weights.
#
#   OUT=/some/dir scripts/device_check.sh [PART ...]      (default OUT: runs/device_check)
#   PART: env step_eager step_compile step_cudagraphs train        (default: all five, in this order)
#
# Each part writes $OUT/<name>.json and $OUT/<name>.log; one that fails or runs past its timeout leaves its
# log, the others still run, and $OUT/summary.json collects what finished. The script has not run on a GPU
# yet; the compiled parts compile the 1B model first (minutes). Under a 10-minute command limit, run it in
# two calls:  scripts/device_check.sh env step_eager train   then   scripts/device_check.sh step_compile step_cudagraphs
# Needs a CUDA build of torch. vgmvs need not be installed: without the `vgmvs` entry point the same command
# runs as `python -m vgmvs_vggt.cli vggt ...` from this checkout.
set -u
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/device_check}
mkdir -p "$OUT"

if command -v vgmvs >/dev/null 2>&1 && vgmvs vggt bench --help >/dev/null 2>&1; then
    VGGT=(vgmvs vggt)
else
    export PYTHONPATH="$PWD:$PWD/plugins${PYTHONPATH:+:$PYTHONPATH}"
    VGGT=(python -m vgmvs_vggt.cli vggt)
fi
STEP=(bench --preset vggt_omega_1b --height 480 --width 640 --device cuda --dtype bfloat16 --autocast bf16
      --no-pair --json)
TRAIN=(bench --train --preset vggt_omega_small --height 128 --width 160 --batch 16 --device cuda --json)

run() {  # run NAME TIMEOUT_S CMD...: CMD's stdout (JSON) to $OUT/NAME.json, stderr to $OUT/NAME.log
    local name=$1 limit=$2 start rc
    shift 2
    start=$(date +%s)
    timeout "$limit" "$@" > "$OUT/$name.json" 2> "$OUT/$name.log"
    rc=$?
    echo "$name: rc $rc, $(( $(date +%s) - start )) s" | tee -a "$OUT/parts.txt"
    [ "$rc" -eq 0 ] || mv "$OUT/$name.json" "$OUT/$name.failed.txt"
}

for part in ${*:-env step_eager step_compile step_cudagraphs train}; do
    case $part in
        env)
            nvidia-smi > "$OUT/nvidia-smi.txt" 2>&1
            run env 60 python -c 'import json, platform, torch
ok = torch.cuda.is_available()
print(json.dumps({"torch": torch.__version__, "cuda": torch.version.cuda, "cuda_available": ok,
                  "gpu": torch.cuda.get_device_name(0) if ok else None, "python": platform.python_version(),
                  "cpu_count": __import__("os").cpu_count()}))' ;;
        step_eager) run step_eager 240 "${VGGT[@]}" "${STEP[@]}" --iters 200 --warmup 20 ;;
        step_compile) run step_compile 420 "${VGGT[@]}" "${STEP[@]}" --iters 200 --warmup 10 --compile default ;;
        step_cudagraphs)
            run step_cudagraphs 420 "${VGGT[@]}" "${STEP[@]}" --iters 200 --warmup 10 --compile reduce-overhead ;;
        train)
            run train_small_fp32 150 "${VGGT[@]}" "${TRAIN[@]}" --autocast none --iters 50 --warmup 5
            run train_small_bf16 150 "${VGGT[@]}" "${TRAIN[@]}" --autocast bf16 --iters 50 --warmup 5 ;;
        *) echo "unknown part $part (env step_eager step_compile step_cudagraphs train)" >&2; exit 2 ;;
    esac
done

python - "$OUT" <<'EOF'
import json, sys
from pathlib import Path

out = Path(sys.argv[1])
summary = {}
for p in sorted(out.glob("*.json")):
    if p.name == "summary.json":
        continue
    try:
        r = json.loads(p.read_text())
    except ValueError:
        continue
    if "step_cached" in r:
        s = r["step_cached"]
        summary[p.stem] = {"median_ms": s["median_ms"], "p90_ms": s["p90_ms"], "hz": 1000.0 / s["median_ms"],
                           "compile": r.get("compile"), "device": r["device"], "dtype": r["dtype"],
                           "peak_gpu_mib": r.get("peak_gpu_mib")}
    elif "pairs_per_s" in r:
        summary[p.stem] = {"pairs_per_s": r["pairs_per_s"], "step_median_ms": r["step"]["median_ms"],
                           "autocast": r["autocast"], "device": r["device"], "peak_gpu_mib": r.get("peak_gpu_mib")}
    else:
        summary[p.stem] = r
(out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
print(json.dumps(summary, indent=2))
EOF
