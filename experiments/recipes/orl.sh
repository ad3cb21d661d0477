#!/bin/bash
# overtaking_v0, SAC alone, road-position action, the footprint chart as the reward; $1 seed $2 out; R = reward mode/spec suffix
exec .venv/bin/tscbench train overtaking_v0 --steps ${STEPS:-200000} --eval-every 25000 --seed $1 --reward ${MODE:-paper} \
  --lateral road --reward-spec "ego=overtaking_lanes${RT-:paper}" --success-chart overtaking_lanes \
  --transfer other_speed=10 --out $2 ${EXTRA}
