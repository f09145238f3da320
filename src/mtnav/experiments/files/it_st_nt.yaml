# Table 1 row 3: intuition, search and navigation thinking.
description: IT + ST + NT
dataset: ithor
model: it_st_nt
