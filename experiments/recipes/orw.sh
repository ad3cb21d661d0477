#!/bin/bash
# overtaking_v0, SAC alone, road-position action, footprint chart with robustness shaping (orr), Other's speed drawn per world U[0, SPREAD]; $1 seed $2 out
exec .venv/bin/tscbench train overtaking_v0 --steps ${STEPS:-200000} --eval-every 25000 --seed $1 --reward progress \
  --lateral road --reward-spec "ego=overtaking_lanes*10@2,5\$10:delta" --success-chart overtaking_lanes --alpha-min 0.05 \
  --param other_speed_spread=${SPREAD:-6} --out $2 ${EXTRA}
