name: overtaking_oncoming_clear
description: >-
  The consequence of overtaking_oncoming_rule as a one-view invariant: at every sample, Ego's
  footprint is off the left lane, or the oncoming car is farther ahead than the safe distance
  (25 m + 3 s x the closing speed ego.v + oncoming.v), or already past Ego (d < -2 m, d between
  rear axles). The rule's premise is true on every sample from 1 on, so the rule is violated
  exactly when this view fails at some sample from 1 on (sample 0 is the spawn, where Ego is on
  the right lane). Not a rule of its own; monitored so that a reward spec can pay it as a cost
  (-1 per sample while the view does not hold: issue 21, stop 40), where the rule itself can
  only be paid once, when it breaks for good.
entities: {ego: vehicle, oncoming: vehicle}
regions:
  left_lane: {y_min: 0.0, y_max: 4.0}
chart:
  node: CLEAR
  view: >-
    not overlaps(ego, left_lane) or oncoming.x - ego.x > 25 + 3 * (ego.v + oncoming.v)
    or oncoming.x - ego.x < -2
