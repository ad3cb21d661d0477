#!/bin/bash
# adversarial but lawful A and C (issue 22 item 4): ctw.sh's chart-taught terms plus a=/c=zipper_rule*AK:adversary (paid for lowering b's
# clipped, normalised margins on the zipper rule, scenarios/reward_adversary.py); DRV: the driver of b (default compliant); $1 seed $2 out $3 steps
SPEC='a=zipper_a_own*10@2,300~0.5,1$1:delta!0; a=zipper_safe_a*'"${SF:-1}"':cost; a=zipper_flow_a*'"${FW:-0.3}"':cost; c=zipper_c_own*10@2,300~0.5,1$1:delta!0; c=zipper_c*'"${CQ:-20}"':delta!0; c=zipper_safe_c*'"${SF:-1}"':cost; c=zipper_flow_c*'"${FW:-0.3}"':cost; a=zipper_speed_a*'"${SW:-1}"':cost; c=zipper_speed_c*'"${SW:-1}"':cost; a=zipper_resume_a*'"${RW:-0.3}"':cost; c=zipper_resume_c*'"${RW:-0.3}"':cost; a=zipper_rule*'"${AK:-5}"':adversary; c=zipper_rule*'"${AK:-5}"':adversary'
exec .venv/bin/python -m tscbench train zipper_v1 --role a --role c --driver b=${DRV:-compliant} --eval-driver b=compliant \
  --steps ${3:-150000} --eval-every ${EV:-50000} --eval-episodes ${EE:-20} --final-episodes ${FE:-20} --lateral lane --gamma 0.995 --max-brake 4 --reward progress --reward-spec "$SPEC" --success-chart zipper_script \
  --param collision_penalty=${CP:-10} --param offroad_penalty=${CP:-10} --param blocked_penalty=${CP:-10} --param terminate_on_blocked=false \
  --param spawn_spread=0.5 --seed $1 --out $2 ${EXTRA}
