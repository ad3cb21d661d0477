#!/bin/bash
# chart-taught A and C (ctc.sh; DRV: the driver of b, default mix:compliant+wide; BON: the robustness bonus of the own-script terms, default @2,300, empty for none) plus the speed-limit charts (weight SW) and the drive-on-past-the-works charts (weight RW) as costs, and (PW set) the keep-pace charts (weight PW) as costs; $1 seed $2 out
SPEC='a=zipper_a_own*10'"${BON-@2,300}"'~0.5,1$1:delta!0; a=zipper_safe_a*'"${SF:-1}"':cost; a=zipper_flow_a*'"${FW:-0.3}"':cost; c=zipper_c_own*10'"${BON-@2,300}"'~0.5,1$1:delta!0; c=zipper_c*'"${CQ:-20}"':delta!0; c=zipper_safe_c*'"${SF:-1}"':cost; c=zipper_flow_c*'"${FW:-0.3}"':cost; a=zipper_speed_a*'"${SW:-1}"':cost; c=zipper_speed_c*'"${SW:-1}"':cost; a=zipper_resume_a*'"${RW:-0.3}"':cost; c=zipper_resume_c*'"${RW:-0.3}"':cost'"${PW:+; a=zipper_pace_a*$PW:cost; c=zipper_pace_c*$PW:cost}"
exec .venv/bin/tscbench train zipper_v1 --role a --role c --driver b=${DRV:-mix:compliant+wide} --eval-driver b=compliant \
  --steps ${3:-400000} --eval-every 40000 --lateral lane --gamma 0.995 --max-brake 4 --reward progress --reward-spec "$SPEC" --success-chart zipper_script \
  --param collision_penalty=${CP:-10} --param offroad_penalty=${CP:-10} --param blocked_penalty=${CP:-10} --param terminate_on_blocked=false \
  --param spawn_spread=0.5 --seed $1 --out $2 ${TS:+--train-shield $TS} ${EXTRA}
