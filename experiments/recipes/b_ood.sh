#!/bin/bash
# A B checkpoint in the bench against traffic and worlds it never trained with (docs/results.md, stop 40): the shipped
# traffic, the scripted reactive, cloned, stop 38's chart-taught and the adversarial A/C, the works 50 m earlier and
# the wider spawn; 50 episodes each from seed 4242. $1 the B checkpoint folder, $2 a tag; writes runs/bood/TAG-COND/
# and one summary line per condition on stdout.
B=$1; tag=$2
mkdir -p runs/bood
for cond in "shipped|" "builtin|--agents builtin" "cloned|--agents examples/cloned_zipper_v1" \
    "chart38|--agents examples/chart_taught_zipper_v1" "adversary|--agents examples/adversary_zipper_v1" \
    "works250|--param works_x=250" "spread1|--param spawn_spread=1"; do
  name=${cond%%|*}; opts=${cond#*|}
  out=runs/bood/$tag-$name
  timeout 1200 .venv/bin/tscbench run zipper_v1 --controller "checkpoint:$B" --episodes 50 --seed 4242 --workers 1 $opts \
    --out "$out" > "$out.txt" 2>&1
  echo "$tag $name rc=$? $(grep -E '^episodes' "$out.txt") | $(grep -E 'collisions caused' "$out.txt")"
done
