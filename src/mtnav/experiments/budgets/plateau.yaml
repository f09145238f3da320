# Every row the paper reports, trained until it has learned (issue #23): the `small` model and the quick preset's
# schedule, with the plateau rule (mtnav.train.stopping) instead of a guessed length. Each run validates every 250k
# environment steps on the first 50 val episodes of each room type (200) and stops once its best val SR has risen
# by less than 2 points over the last 1M steps, not before 1.5M and at most 4M steps. R_MA is paid over the paper's
# share (1/15) of the maximum, i.e. the episodes begun in the first 267k steps. The checkpoint is the best on val;
# iTHOR is tested on 250 episodes of each room type (1,000), RoboTHOR on its 500 val episodes (it has no test
# list), as `standard` does. Three seeds for every row; the paper-size MT is one run of a fixed 1M steps (about
# 3.4x slower a step than `small` here), a check row. Two runs side by side, one core each.
# plan: the compute plan's guesses before any run here has finished (then the measured rates replace them):
# steps from the learning-curve study (MT flat from ~1M, so ~2M with the rule; the others nearer the minimum),
# rates of one job beside another on a 2-core Xeon (the quickstart's 3,400 steps/s on 2 threads for MT; Baseline
# and DOA relative to MT as in docs/results/task_rules).
description: every row of the paper at its plateau (small model, stop when val SR rose < 2 points over 1M steps, 1.5M-4M; 3 seeds; paper-size MT 1M steps, 1 seed)
seeds: [0, 1, 2]
seed_counts: {mt_paper: 1}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 250}
  robothor: {path: data/robothor, scenes: [robothor], split: val, episodes: 500}
train:
  preset: quick
  options: {total_steps: 4000000, min_steps: 1500000, plateau_window: 1000000, plateau_delta: 2.0,
            val_interval: 250000, val_episodes: 50, ckpt_interval: 250000, keep_last: 1}
  model_options: {size: small}
experiment_options:
  mt_paper: {total_steps: 1000000, min_steps: 0, plateau_window: 0, precision: auto, num_envs: 32, rollout: 20}
eval:
  record_episodes: 10
experiments: [random, baseline, doa, mt, it_st, it_st_nt, it_st_nt_et, no_mtc, no_rma, rma_all, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt, mt_paper]
figure_experiment: mt
plan:
  steps: {default: 2000000, baseline: 1750000, doa: 1750000, robothor_baseline: 1750000, robothor_doa: 1750000,
          mt_paper: 1000000}
  rates: {default: 1700, baseline: 3500, robothor_baseline: 3500, doa: 2000, robothor_doa: 2000, mt_paper: 500}
