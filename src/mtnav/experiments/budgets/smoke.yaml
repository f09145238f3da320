# Every table and figure from a tiny run: a few scenes, a few hundred steps, a few episodes. For tests and for
# trying the pipeline (<= 3 minutes on 2 CPU cores). Its numbers say nothing about the methods.
description: smoke test of the report pipeline (tiny data and budget; the numbers are meaningless)
seeds: [0, 1]
jobs: 2
datasets:
  ithor:
    path: "{out}/data/ithor"
    # one train, val and test scene per room type
    scenes: [FloorPlan1, FloorPlan201, FloorPlan301, FloorPlan401, FloorPlan21, FloorPlan221, FloorPlan321,
             FloorPlan421, FloorPlan26, FloorPlan226, FloorPlan326, FloorPlan426]
    split: test
    episodes: 3
  robothor:
    path: "{out}/data/robothor"
    scenes: [FloorPlan_Train1_1, FloorPlan_Train1_2, FloorPlan_Val1_1, FloorPlan_Val2_1]
    split: test
    episodes: 6
train:
  preset: quick
  options: {total_steps: 640, num_envs: 8, rollout: 8, val_interval: 0, val_episodes: 1, val_envs: 4,
            ckpt_interval: 0, log_interval: 5, keep_last: 1}
  model_options: {size: small, rma_episodes: 10}
eval:
  record_episodes: 1
experiments: [random, baseline, it_st, it_st_nt, it_st_nt_et, mt, no_mtc, no_rma, rma_all, doa, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt]
figure_experiment: mt
