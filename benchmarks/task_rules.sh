#!/usr/bin/env bash
# The runs behind docs/results/task_rules/: MT (2M steps), DOA and Baseline (1.5M, the small model) on the quick
# preset, seeds 0 and 1 side by side at one thread each, then each best-on-val checkpoint on 1,000 val episodes,
# recorded (for benchmarks/done_analysis.py).
#   bash benchmarks/task_rules.sh DATA OUT [key=value ...]          # e.g. data/ithor runs/task_rules/after
#   MODELS="mt" bash benchmarks/task_rules.sh data/ithor OUT move_ahead_on_collision=false
# "before" is the same on the code before issue #22 (git checkout beee3e7) and its data (mtnav data build).
set -euo pipefail
DATA=$1; OUT=$2; shift 2
MODELS=${MODELS:-"mt doa baseline"}
mkdir -p "$OUT"
run() {  # name seed options...
  local name=$1 seed=$2; shift 2
  mtnav train quick seed="$seed" threads=1 data="$DATA" progress=false "$@" --run-dir "$OUT/${name}_s$seed" \
    > "$OUT/${name}_s$seed.log" 2>&1
  mtnav eval --agent "$OUT/${name}_s$seed/checkpoints/best.pt" --data "$DATA" --split val --episodes 250 \
    --threads 1 --record --out "$OUT/${name}_s${seed}_val.json" > "$OUT/${name}_s${seed}_eval.log" 2>&1
}
for model in $MODELS; do
  case $model in
    mt) opts=(model=small total_steps=2000000) ;;
    doa|baseline) opts=(model="$model" size=small total_steps=1500000) ;;
    *) echo "unknown model $model" >&2; exit 2 ;;
  esac
  run "$model" 0 "${opts[@]}" "$@" & run "$model" 1 "${opts[@]}" "$@" & wait
done
