# Table 2 row 3: MT trained with the base reward only.
description: MT -> No R_MA
dataset: ithor
model: no_rma
