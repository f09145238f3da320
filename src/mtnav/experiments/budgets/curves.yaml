# The learning-curve study behind the `standard` budget and the quickstart's length (docs/results/curves/): the
# quick preset's schedule and `small` model, unchanged but for its length, validated every 250k environment steps
# on the first 50 val episodes of each room type (200). Baseline, IT+ST and DOA train 1.5M steps, MT 2M (about
# the longest run the 15-minute quickstart affords on 2 cores: MT's runs here are the quickstart's, seeded 0 and
# 1, with the quick preset's own validation). MT at the paper's size (bf16 matmuls, about 3.4x slower a step
# here) trains 400k steps, validated every 100k: as far as the budget goes. Two seeds, two runs side by side (one
# core each). The final evaluation is each run's best-on-val checkpoint on 250 val episodes of each room type
# (1,000), as the quickstart evaluates; benchmarks/curves_test.py evaluates the same checkpoints on test.
# Paper-size MT keeps the studied 32 envs x 20 steps: the quick preset's wider 128 x 5 was checked for the small
# model, and at the paper size it learned less by 400k steps (docs/results/speed/).
description: learning curves to MT's plateau (small model; 1.5M steps a run, MT 2M, paper-size MT 400k; 2 seeds; val only)
seeds: [0, 1]
jobs: 2
datasets:
  ithor: {path: data/ithor, split: val, episodes: 250,
          selection_overlap: "a study of val learning curves: its final figures are val figures, never test results"}
train:
  preset: quick
  options: {total_steps: 1500000, val_interval: 250000, val_episodes: 50, ckpt_interval: 250000, keep_last: 1}
  model_options: {size: small}
experiment_options:
  mt: {total_steps: 2000000}
  mt_paper: {total_steps: 400000, val_interval: 100000, precision: auto, num_envs: 32, rollout: 20}
eval:
  record_episodes: 10
experiments: [random, baseline, it_st, doa, mt, mt_paper]
figure_experiment: mt
