# One experiment at two seeds on the 4-scene test dataset: `mtnav experiment train` under torchrun (tests).
description: torchrun test of `mtnav experiment train`
seeds: [0, 1]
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
experiments: [baseline]
figure_experiment: baseline
