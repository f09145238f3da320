# Every row the paper reports at the release's budget (issues #32 and #33): 30M environment steps a run, which is
# more than the release's own Baseline saw (29.2M frames; its MT 18.4M). The budget study (docs/results/budget/)
# found the peers still rising at 10-30M steps where the plateau report had stopped them at 3-4M, so every run
# trains to the fixed budget: no flatness test (the study's rule, mtnav.config.stopping.BUDGET_RULE, would stop the
# Baseline near 22M and save little elsewhere). The `small` model on the quick preset's schedule; every run
# validates on all 1,000 val episodes (250 of each room type) every 1M steps, 5 standard errors of a 1,000-episode
# SR apart at most. R_MA is paid over the paper's share (1/15) of the 30M. Every row trains the same seeds, so its
# differences pair by seed. The jobs run in stages, the rows that decide the most claims first, each stage seed by
# seed: MT and DOA (6 iTHOR claims, 2 RoboTHOR), then the Baseline and IT+ST (7 more iTHOR claims, 1 RoboTHOR),
# MT-ZS (its 2 sanity rows and Table 9), IT+ST+NT and IT+ST+NT+ET (Table 1's 3 more), Table 2's ablations (3), then
# Random and the paper-size MT. A claim is judged only on paired seeds, so a sitting cut short leaves whole claims
# judged rather than every row at one seed, which judges none. iTHOR is tested on 250 episodes of each room type (1,000);
# RoboTHOR on 500 episodes of its Val2-3 apartments (its test split here; Val1 chooses the checkpoints). The
# paper-size MT is a check row of 5M steps.
# plan: each job's rate as one of two side by side, measured idle on a 2-core AMD EPYC by `mtnav bench rows --runs
# BUDGET_DIR` (the budget study's trained checkpoints, after the throughput work of #32; env steps/s): Baseline
# 15.4k, IT+ST 9.45k, DOA 9.8k, MT 6.8k; the other MT-like rows at MT's rate, RoboTHOR as its iTHOR row, the
# paper-size MT as measured before. Validation adds about 2 % (2-10 s a million steps on 1,000 val episodes).
description: every row of the paper at the release's budget (small model, 30M env steps a run, val on all 1,000 val episodes every 1M; 3 seeds; paper-size MT 5M, 1 seed)
seeds: [0, 1, 2]
seed_counts: {mt_paper: 1}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 250}
  robothor: {path: data/robothor, scenes: [robothor], split: test, episodes: 500}
train:
  preset: quick
  options: {total_steps: 30000000, val_interval: 1000000, val_episodes: 250, ckpt_interval: 500000, keep_last: 1}
  model_options: {size: small}
experiment_options:
  mt_paper: {total_steps: 5000000, precision: auto, num_envs: 32, rollout: 20}
eval:
  record_episodes: 10
experiments: [random, baseline, it_st, doa, mt, it_st_nt, it_st_nt_et, no_mtc, no_rma, rma_all, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt, mt_paper]
stages: [[doa, mt, robothor_doa, robothor_mt], [baseline, it_st, robothor_baseline], [mt_zs_18_4, mt_zs_14_8],
         [it_st_nt, it_st_nt_et], [no_mtc, no_rma, rma_all]]
figure_experiment: mt
plan:
  steps: {default: 30000000, mt_paper: 5000000}
  rates: {default: 6800, baseline: 15400, robothor_baseline: 15400, it_st: 9450, doa: 9800, robothor_doa: 9800,
          mt_paper: 350}
