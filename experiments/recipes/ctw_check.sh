#!/bin/bash
# tscbench reward-check on ctw.sh's reward spec and parameters (the same variables: FW RW CP SF CQ SW BON PW and EXTRA's --param items), roles a and c
eval "$(sed -n 's/^SPEC=/SPEC=/p' experiments/recipes/ctw.sh)"
PARAMS=$(echo " ${EXTRA}" | grep -o -- '--param [^ ]*' | tr '\n' ' ')
exec .venv/bin/tscbench reward-check zipper_v1 --role a --role c --reward-spec "$SPEC" --success-chart zipper_script --gamma 0.995 --no-progress \
  --param action_repeat=5 --param reward_period=1 --param reward_mode=progress \
  --param collision_penalty=${CP:-10} --param offroad_penalty=${CP:-10} --param blocked_penalty=${CP:-10} --param terminate_on_blocked=false \
  --param spawn_spread=0.5 ${PARAMS} "$@"
