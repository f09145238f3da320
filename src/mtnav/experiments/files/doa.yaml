# DOA, the paper's main comparison: intuition + DOA-style object attention, base reward (Tables 3, 5, 7, 10, 12).
description: DOA
dataset: ithor
model: doa
