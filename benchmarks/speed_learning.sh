#!/usr/bin/env bash
# Issue #12's learning check: the quick preset trained eager (compile=off, the earlier code path) and compiled
# (compile=on, what `auto` picks for it), 2 seeds each, same env steps; each run's best-on-val checkpoint is then
# evaluated on the first 250 val episodes of each room type (1,000). Two runs at a time, one thread each. The
# quick preset as it was then (500k steps, validated on 100 episodes every 100k): it now trains 2M steps.
#   bash benchmarks/speed_learning.sh [OUT]     (OUT defaults to runs/speed)
set -euo pipefail
out=${1:-runs/speed}
data=${DATA:-data/ithor}
mkdir -p "$out"

run() {  # NAME ARGS...: train into $out/NAME and evaluate it on val
  local name=$1; shift
  [ -f "$out/$name/eval.json" ] && return 0
  mtnav train quick total_steps=500000 val_interval=100000 val_episodes=25 ckpt_interval=50000 "$@" \
    data="$data" threads=1 progress=false --run-dir "$out/$name" > "$out/$name.log" 2>&1
  mtnav eval --agent "$out/$name/checkpoints/best.pt" --data "$data" --split val --episodes 250 --threads 1 \
    --out "$out/$name/eval.json" >> "$out/$name.log" 2>&1
}

for s in 0 1; do
  run "eager_s$s" compile=off seed=$s &
  run "compiled_s$s" compile=on seed=$s &
  wait
done
python - "$out" <<'PY'
import json, sys
from pathlib import Path
out = Path(sys.argv[1])
for name in sorted(p.name for p in out.iterdir() if (p / "eval.json").is_file()):
    s = json.loads((out / name / "eval.json").read_text())["summary"]
    summary = json.loads((out / name / "metrics" / "summary.json").read_text())
    print(f"{name:14s} val SR {100 * s['success']:5.1f}  SPL {100 * s['spl']:5.1f}  train {summary.get('seconds', 0):6.0f} s")
PY
