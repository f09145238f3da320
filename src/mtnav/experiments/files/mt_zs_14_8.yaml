# MT-ZS on the 14/8 split (Tables 4, 9).
description: MT-ZS (14/8)
dataset: ithor
model: mt_zs
model_overrides: {zs_split: 14/8}
