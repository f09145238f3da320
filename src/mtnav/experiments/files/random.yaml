# Uniform random actions (Done included): nothing to train.
description: Random
dataset: ithor
model: random
