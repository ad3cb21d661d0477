#!/bin/bash
# beside snap_eval.sh / more_eval.sh: the Bs no training or tuning saw, policies alone (no shield), 10 episodes each at --seed 4242
# (the bundled example controller, the scripted violators late and cut_in; ood_*.txt), and the stress suite with the deployed
# RSS shield forced on (--shield: a chart-taught checkpoint declares none, so the declared mode runs it without;
# stop 39 found that the runs of stops 38 and 39 had measured the policy alone there) (stress_shield.txt), for $1 (a/ c/)
D=$1
for c in "exec:python examples/zipper_b_controller.py" late cut_in; do
  n=$(echo "$c" | sed 's/exec:python examples\/zipper_b_controller.py/example/')
  .venv/bin/tscbench run zipper_v1 --controller "$c" --agents $D --no-shield --episodes 10 --seed 4242 --out $D/ood_$n --quiet --plots none > $D/ood_$n.txt 2>&1
done
.venv/bin/tscbench stress zipper_v1 --agents $D --episodes 10 --seed 1000 --shield --out $D/stress_shield --quiet > $D/stress_shield.txt 2>&1
