#!/usr/bin/env bash
# The studies behind issue #10's resolution (the quick and paper presets' schedules, the default changes) and
# issue #11's (real grids), as run for docs/results/protocol/. Each run: train, then evaluate its best-on-val
# checkpoint on the first 250 val episodes of each room type (1,000). On 2 cores run two at a time, one thread
# each; the whole study is about 4 hours of one core.
#   bash benchmarks/protocol_study.sh [OUT]     (OUT defaults to runs/protocol)
set -euo pipefail
out=${1:-runs/protocol}
data=${DATA:-data/ithor}
mkdir -p "$out"

run() {  # NAME DATA ARGS...: train into $out/NAME and evaluate it on val
  local name=$1 d=$2; shift 2
  [ -f "$out/$name/eval.json" ] && return 0
  # the quick preset as it was for this study (500k steps): it now trains 2M; later arguments still override
  mtnav train "$1" total_steps=500000 val_interval=100000 val_episodes=25 ckpt_interval=50000 "${@:2}" \
    data="$d" threads=1 progress=false --run-dir "$out/$name"
  mtnav eval --agent "$out/$name/checkpoints/best.pt" --data "$d" --split val --episodes 250 --threads 1 \
    --out "$out/$name/eval.json"
}

family="lr=1e-4 adam_eps=1e-3 amsgrad=true gae_lambda=1.0 max_grad_norm=100"  # the field's A3C settings
curve="total_steps=100000 val_interval=25000 val_episodes=50"
old="done_logit_scale=0 egocentric_frame=heading collisions=any move_ahead_on_collision=false search_reward=detected history_capacity=100"
for s in 0 1; do
  # 1. the update schedule: A3C (the paper's trainer, the field's settings) against the batched trainer with the
  #    quick preset's schedule and with the field's settings at the old paper preset's batch, same model and steps
  run "st_a3c_s$s" "$data" quick trainer=a3c workers=2 $family $curve ckpt_interval=50000 seed=$s
  run "st_quick_s$s" "$data" quick $curve seed=$s
  run "st_family_s$s" "$data" quick $family num_envs=128 $curve seed=$s
  # 2. the Baseline with its target signal, and MT, with the paper's defaults and with all the earlier ones
  run "base_new_s$s" "$data" quick model=baseline seed=$s
  run "mt_new_s$s" "$data" quick seed=$s
  run "mt_old_s$s" "$data" quick seed=$s $old
done
for s in 0 1; do  # 3. one earlier default restored at a time
  run "loo_bonus_s$s" "$data" quick seed=$s move_ahead_on_collision=false
  run "loo_done_s$s" "$data" quick seed=$s done_logit_scale=0
done
mtnav eval --agent random --data "$data" --split val --episodes 250 --out "$out/random_val.json"
# 4. the exploration memory's size only matters at evaluation (training episodes are 30 steps)
for s in 0 1; do
  mtnav eval --agent "$out/mt_new_s$s/checkpoints/best.pt" --data "$data" --split val --episodes 250 --threads 1 \
    --task history_capacity=100 --out "$out/mt_new_s$s/eval_hist100.json"
done
# 5. issue #11: the quick preset on the real grids against the reconstruction, same code
mtnav data build --out data/ithor_recon --grids reconstructed
for s in 0 1; do
  run "g_real_s$s" "$data" quick seed=$s
  run "g_recon_s$s" data/ithor_recon quick seed=$s
done
mtnav viz curves "A3C (field settings)=$out/st_a3c_s0,$out/st_a3c_s1" \
  "batched, quick schedule=$out/st_quick_s0,$out/st_quick_s1" \
  "batched, field settings, 128 envs=$out/st_family_s0,$out/st_family_s1" --out "$out/schedule_curves.png"
