# The paper's protocol: the paper-size models, 3M training episodes each (R_MA in the first 0.2M), every test
# episode. For GPUs or torch.distributed: each run can be trained on its own with
#   torchrun --nproc_per_node N -m mtnav.cli.main experiment train EXPERIMENT --budget paper --seed S
# and `mtnav report paper` then finds it and only evaluates.
description: the paper's protocol (paper-size models, 3M episodes per run, 3 seeds)
seeds: [0, 1, 2]
jobs: 1
datasets:
  ithor: {path: data/ithor, split: test}
  robothor: {path: data/robothor, scenes: [robothor], split: test}
train:
  preset: paper
  options: {keep_last: 1}  # a paper-size training checkpoint is large
  model_options: {size: paper, rma_episodes: 200000}
eval:
  record_episodes: 25
experiments: [random, baseline, it_st, it_st_nt, it_st_nt_et, mt, no_mtc, no_rma, rma_all, doa, mt_zs_18_4,
              mt_zs_14_8, robothor_random, robothor_baseline, robothor_doa, robothor_mt]
figure_experiment: mt
