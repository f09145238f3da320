# Table 2 row 2: MT without the multiple-thinking-collaboration module.
description: MT -> No MTC
dataset: ithor
model: no_mtc
