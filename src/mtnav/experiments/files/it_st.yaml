# Table 1 row 2: intuition + search thinking, with MTC and the search reward.
description: IT + ST
dataset: ithor
model: it_st
