# The paper's baseline: intuition thinking only, base reward R_B (Table 1 row 1; Tables 3, 5, 7).
description: Baseline (IT + R_B)
dataset: ithor
model: baseline
