# Table 1 row 4: all but obstacle thinking.
description: IT + ST + NT + ET
dataset: ithor
model: it_st_nt_et
