# RoboTHOR (60 train / 15 val apartments; evaluated on val, RoboTHOR has no test split): Tables 3 and 8.
description: MT (RoboTHOR)
dataset: robothor
model: mt
