# The release's budget (issue #32): every row of Table 1's first and last lines and DOA, trained to 30M
# environment steps, more than the release's own Baseline saw (izilu/MT names its trained models by frames:
# Baseline 29.2M, MT 18.4M). The `small` model on the quick preset's schedule, today's task rules, one seed each.
# Every run validates on all 1,000 val episodes (250 of each room type) every 1M steps and logs SR, L>=5 SR, SPL,
# CP and the share of each action (the curves of docs/results/budget/); no stopping rule, so the curves say where
# each row stops rising. R_MA is paid over the paper's share (1/15) of the 30M, i.e. the first 2M steps. The
# checkpoint is the best on val; it is tested on 250 episodes of each room type (1,000). Two runs side by side,
# one core each, resumable across sittings (a checkpoint every 500k steps). Baseline and IT+ST come first: they
# are the rows whose behaviour at this budget is not known yet.
description: the release's budget (small model, 30M env steps a run, val on all 1,000 val episodes every 1M; 1 seed)
seeds: [0]
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 250}
train:
  preset: quick
  options: {total_steps: 30000000, val_interval: 1000000, val_episodes: 250, ckpt_interval: 500000, keep_last: 1}
  model_options: {size: small}
eval:
  record_episodes: 10
experiments: [random, baseline, it_st, mt, doa]
figure_experiment: mt
plan:
  steps: {default: 30000000}
  rates: {default: 3500}
