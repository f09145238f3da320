# The whole protocol at a budget two CPU cores finish in <= 30 minutes: the `small` model and the `quick`
# training preset shortened to 300k environment steps a run, two runs side by side (one core each). The main
# comparison (Random, Baseline, DOA, MT on iTHOR and RoboTHOR) has two seeds; the ablations and zero-shot runs
# one. Evaluated on 500 iTHOR test episodes (125 of each room type) and 500 RoboTHOR episodes of its Val2-3 apartments (Val1 chooses checkpoints).
description: the paper's protocol at a 2-CPU budget (small model, 300k steps a run; 2 seeds for the main comparison, 1 for the ablations and zero-shot)
seeds: [0, 1]
first_seed_only: [it_st, it_st_nt, it_st_nt_et, no_mtc, no_rma, rma_all, mt_zs_18_4, mt_zs_14_8]
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 125}
  robothor: {path: data/robothor, scenes: [robothor], split: test, episodes: 500}
train:
  preset: quick
  options: {total_steps: 300000, val_interval: 100000, val_episodes: 15, ckpt_interval: 100000}
  # R_MA in the first 1,200 of ~18k training episodes, about the paper's 0.2M of 3M
  model_options: {size: small}  # R_MA: the paper's share (1/15) of each run's length
eval:
  record_episodes: 10
experiments: [random, baseline, it_st, it_st_nt, it_st_nt_et, mt, no_mtc, no_rma, rma_all, doa, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt]
figure_experiment: mt
