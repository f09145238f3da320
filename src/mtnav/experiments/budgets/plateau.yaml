# Every row the paper reports, trained until it has learned (issue #23): the `small` model and the quick preset's
# schedule, with the plateau rule (mtnav.config.stopping) instead of a guessed length. Each run validates every 250k
# environment steps on the first 50 val episodes of each room type (200) and stops once its best val SR has risen
# by less than 2 points over the last 1M steps, not before 3M and at most 4M steps. The minimum was 1.5M in the
# first two sittings; a 4M-step IT+ST without the rule (docs/results/plateau) sat on the turning-in-place plateau
# to 1.5M and left it after 2M, so the minimum became 3M and the runs that had stopped earlier were extended
# (`mtnav report` extends a finished run its budget's rule would not have stopped). R_MA is paid over the paper's
# share (1/15) of the maximum, i.e. the episodes begun in the first 267k steps. The checkpoint is the best on val;
# iTHOR is tested on 250 episodes of each room type (1,000), RoboTHOR on 500 episodes of its Val2-3 apartments
# (the test split here, as in `standard`; Val1 chooses the checkpoints: RoboTHOR has no test list of its own). Three seeds for Tables 1, 3/7 and RoboTHOR; two for Table 2's and Table 4's rows (the
# issue's rule when the plan is far above ~10 hours: the first sitting measured ~1,000 steps/s a run, two side by
# side, and MT-like runs stopping at 3-3.25M, so 43 runs came to ~14 hours); the paper-size MT is one run of a fixed
# 1M steps (about 3.4x slower a step than `small` here), a check row. Two runs side by side, one core each; the jobs
# run seed by seed, so a sitting cut short leaves every row at one seed fewer.
# plan: the compute plan's guesses for an experiment none of whose runs has finished here (then its measured rate
# replaces them), from the first sitting on a 2-core Xeon, one job beside another: the MT-like rows stopped at
# 2.5-3.75M steps at 950-1,300 steps/s (so the 3M minimum); Baseline and DOA ran at ~4,500 and ~1,650 steps/s.
description: every row of the paper at its plateau (small model, stop when val SR rose < 2 points over 1M steps, 3M-4M; 3 seeds, Tables 2 and 4 2; paper-size MT 1M steps, 1 seed)
seeds: [0, 1, 2]
seed_counts: {mt_paper: 1, no_mtc: 2, no_rma: 2, rma_all: 2, mt_zs_18_4: 2, mt_zs_14_8: 2}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 250}
  robothor: {path: data/robothor, scenes: [robothor], split: test, episodes: 500}
train:
  preset: quick
  options: {total_steps: 4000000, min_steps: 3000000, plateau_window: 1000000, plateau_delta: 2.0,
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
  steps: {default: 3000000, mt_paper: 1000000}
  rates: {default: 1100, baseline: 4500, robothor_baseline: 4500, doa: 1650, robothor_doa: 1650, mt_paper: 350}
