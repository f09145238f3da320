# Table 2 row 4: R_B + R_MA through the whole of training.
description: R_B + R_MA (all episodes)
dataset: ithor
model: rma_all
