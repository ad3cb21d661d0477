#!/bin/bash
# the walk-through scenario, road-position action, progress change + acceptance bonus, violated value V (default -10), kept by final verdicts; $1 seed $2 out
export PYTHONPATH=/tmp/walk-plugin
exec .venv/bin/tscbench train lane_change_v0 --steps ${STEPS:-150000} --eval-every 25000 --max-brake 3 --lateral road --param offroad_penalty=10 \
  --reward progress --reward-spec "car=lane_change*10\$10:delta!${V:--10}" --success-by final --seed $1 --out $2 ${EXTRA}
