name: overtaking_oncoming_rule
description: >-
  StVO sec. 5(2): overtake only if oncoming traffic is not impeded during the whole manoeuvre, as a
  premise-consequence chart (the seed paper's future work, sec. 4.6). Whenever any part of Ego's
  footprint is on the left lane, the oncoming car (driving towards -x on the left lane) is either
  farther ahead than the safe distance or already past Ego. Distances are between rear axles,
  d = oncoming.x - ego.x; with both cars on their headings the bumper gap is d - 7.3 m while the
  oncoming car is ahead, and the oncoming car is clear behind Ego once d < -1.7 m ("past": d < -2).
  Safe distance: 25 m + 3 s x the closing speed (ego.v + oncoming.v) [m/s]; that is a bumper gap of
  at least 17.7 m plus three seconds of closing, i.e. a time to collision above 3 s (one second to
  react and two to brake or return to the right lane, twice the 1.5 s usually taken as critical),
  so the distance grows with both speeds (at 12 + 15 m/s: 106 m). Premise: history and future are
  true, so the switching points m are 1 .. n-1 and the consequence must hold on [m, n) for every
  one: SAFE holds on every sample from 1 on (sample 0 is the spawn, where Ego is on the right
  lane). A trace of one sample is vacuous. A world without oncoming traffic places the car parked
  behind Ego (scenarios.overtaking_oncoming), where SAFE holds. The rule does not ask Ego to
  overtake; the Fig. 1 chart (overtaking) does.
entities: {ego: vehicle, oncoming: vehicle}
regions:
  left_lane: {y_min: 0.0, y_max: 4.0}
chart:
  premise:
    history: {true: {}}
    future: {true: {}}
  consequence:
    node: SAFE
    view: >-
      not overlaps(ego, left_lane) or oncoming.x - ego.x > 25 + 3 * (ego.v + oncoming.v)
      or oncoming.x - ego.x < -2
