# The report pipeline end to end on the 4-scene test dataset (tests/report/test_report.py): MT trained and evaluated with
# its recorded episode (Figure 6), Random evaluated, MT-ZS 18/4 trained with class embeddings or left out.
description: end-to-end test of the report pipeline (the numbers are meaningless)
seeds: [0]
jobs: 2
datasets:
  ithor:
    path: "{out}/data/ithor"
    scenes: [FloorPlan1, FloorPlan402, FloorPlan21, FloorPlan424]
    split: test
    episodes: 3
train:
  preset: quick
  options: {total_steps: 320, num_envs: 8, rollout: 8, val_interval: 0, val_episodes: 3, val_envs: 4,
            ckpt_interval: 0, log_interval: 5, keep_last: 1}
  model_options: {size: small, rma_episodes: 10}
eval:
  record_episodes: 1
experiments: [random, mt, mt_zs_18_4]
figure_experiment: mt
