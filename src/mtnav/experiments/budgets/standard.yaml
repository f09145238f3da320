# The reproduction budget: the paper's protocol at a size two CPU cores finish in about 30 minutes, with enough seeds
# and episodes for the claims table to say something. The `small` model, the quick preset's schedule (batched A2C,
# compiled step) for 250k environment steps a run, two runs side by side (one core each). Random, Baseline, DOA and
# MT on iTHOR have three seeds; the Table 1 and 2 ablations, MT-ZS and RoboTHOR two. Checkpoints are chosen on the
# first 25 val episodes of each room type (100); iTHOR is tested on 250 episodes of each room type (1,000), as the
# field evaluates, RoboTHOR on 500 episodes of its Val2-3 apartments (Val1 chooses checkpoints). Why 250k (docs/results/curves/, the learning-curve study): MT's
# val SR is 38 % there and flattens at about 80 % from 1M steps on; Baseline, IT+ST and DOA only begin to separate
# after 1M (val SR 5-11 % at 250k, 11-17 % at 500k, 24-38 % at 1.5M). The 60-minute cap allows at most about 500k
# for these 31 trained runs (250k took 29 min), which would not reach that region either, so the budget keeps
# 250k with room for the machine's speed drift; the study's own report checks the main comparison at 1.5-2M.
description: the paper's protocol at a 30-minute 2-CPU budget (small model, 250k steps a run; 3 seeds for Random/Baseline/DOA/MT on iTHOR, 2 for the rest)
seeds: [0, 1, 2]
seed_counts: {it_st: 2, it_st_nt: 2, it_st_nt_et: 2, no_mtc: 2, no_rma: 2, rma_all: 2, mt_zs_18_4: 2,
              mt_zs_14_8: 2, robothor_random: 2, robothor_baseline: 2, robothor_doa: 2, robothor_mt: 2}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 250}
  robothor: {path: data/robothor, scenes: [robothor], split: test, episodes: 500}
train:
  preset: quick
  options: {total_steps: 250000, val_interval: 50000, val_episodes: 25, ckpt_interval: 50000, keep_last: 1}
  # R_MA in the first 1,000 of ~15k training episodes, about the paper's 0.2M of 3M
  model_options: {size: small}  # R_MA: the paper's share (1/15) of each run's length
eval:
  record_episodes: 10
experiments: [random, baseline, it_st, it_st_nt, it_st_nt_et, mt, no_mtc, no_rma, rma_all, doa, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt]
figure_experiment: mt
