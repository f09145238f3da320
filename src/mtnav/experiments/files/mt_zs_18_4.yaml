# MT-ZS on the 18/4 seen/unseen split: trained on the 18 seen classes, evaluated on seen and unseen (Tables 4, 9).
description: MT-ZS (18/4)
dataset: ithor
model: mt_zs
model_overrides: {zs_split: 18/4}
