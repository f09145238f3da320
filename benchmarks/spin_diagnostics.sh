#!/usr/bin/env bash
# Why Baseline turns in place under today's rules (docs/results/plateau): Baseline (small model), 1.5M steps,
# seed 0, one thread, validated as the plateau budget does (200 val episodes every 250k), best-on-val evaluated on
# 1,000 val episodes. Each variant changes one thing from the defaults. Usage: benchmarks/spin_diagnostics.sh DATA OUT
set -eu
DATA=$1; OUT=$2
mkdir -p "$OUT"
run() { # name, options...
  name=$1; shift
  [ -f "$OUT/$name/metrics/summary.json" ] || mtnav train quick model=baseline size=small total_steps=1500000 seed=0 \
     threads=1 val_interval=250000 val_episodes=50 ckpt_interval=250000 keep_last=1 progress=false data="$DATA" "$@" \
     --run-dir "$OUT/$name" > "$OUT/$name.log" 2>&1
  [ -f "$OUT/${name}_val.json" ] || mtnav eval --agent "$OUT/$name/checkpoints/best.pt" --data "$DATA" --split val \
     --episodes 250 --threads 1 --out "$OUT/${name}_val.json" > "$OUT/${name}_eval.log" 2>&1
  # the actions of the first 25 val episodes of each room type, recorded
  [ -f "$OUT/${name}_rec.json" ] || mtnav eval --agent "$OUT/$name/checkpoints/best.pt" --data "$DATA" --split val \
     --episodes 25 --threads 1 --record --out "$OUT/${name}_rec.json" > /dev/null 2>&1
}
run gate_boost done_gate=boost
run rollout20 num_envs=32 rollout=20
