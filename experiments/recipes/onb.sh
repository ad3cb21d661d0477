#!/bin/bash
# overtaking_oncoming_v0, SAC alone, road-position action, footprint chart + the rule; $1 seed $2 out
exec .venv/bin/tscbench train overtaking_oncoming_v0 --steps ${STEPS:-300000} --eval-every 25000 --seed $1 --reward progress \
  --lateral road --reward-spec 'ego=overtaking_lanes*10$10:delta; ego=overtaking_oncoming_rule*10:delta!-3' \
  --success-chart overtaking_lanes --transfer other_speed=8 --transfer oncoming_speed=25 --out $2 ${EXTRA}
