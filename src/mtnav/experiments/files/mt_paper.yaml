# MT at the paper's size (2 x 512 LSTM, 64-channel thinkings), for the learning-curve study: does the larger model
# learn more per environment step than the `small` one the CPU budgets train?
description: MT (paper size)
dataset: ithor
model: mt
model_overrides: {size: paper}
