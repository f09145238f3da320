# The complete MT model: five thinkings, MTC, R_MA in the first C episodes (Tables 1, 2, 3, 5, 7, 10-12; Figure 6).
description: MT
dataset: ithor
model: mt
