name: overtaking_pace_ego
description: >-
  Keep pace on a free way for Ego (StVO sec. 3 (2): without good reason, do not drive so slowly
  that the flow of traffic is impeded): at every sample Ego moves at v >= 5 m/s, or it has a
  reason to wait: Other shares a lane band with Ego (both footprints overlap the lane shrunk by
  0.2 m) and starts within 50 m ahead of Ego's front bumper (rear axles within 54.5 m: 4.5 m of
  car; the scripted patient overtaker waits 45 m behind Other), and the oncoming car has not
  passed Ego (d = oncoming.x - ego.x > -2 m) and is near enough to meet a pass: d < 20 s x
  (12 m/s + oncoming.v), the time a pass at 12 m/s takes at most (the patient overtaker waits
  while d is below about 490 m at the defaults; this bound is 540 m). Waiting behind Other for the
  oncoming car is free; waiting once it has passed, or standing anywhere else, is not. A single
  node over the whole trace ("always"); not a rule the bench judges Ego by; monitored so that a
  reward spec can pay it as a cost (issue 21, stop 40), as zipper_pace_b does for the zipper's b.
entities: {ego: vehicle, other: vehicle, oncoming: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
chart:
  node: PACE
  view: >-
    ego.v >= 5 or (overlaps(ego, right_band) and overlaps(other, right_band) or overlaps(ego, left_band)
    and overlaps(other, left_band)) and other.x > ego.x and other.x - ego.x <= 54.5
    and oncoming.x - ego.x > -2 and oncoming.x - ego.x < 20 * (12 + oncoming.v)
