name: zipper_gap_b
description: >-
  Standstill gap for b, zipper_gap_a's definition with b as the follower: at every sample, each
  other car j (a, c) that shares a lane band with b (both footprints overlap the lane by more than
  0.2 m) and is ahead of it (bumper gap j.x - b.x - 4.5 >= 0 for cars at heading 0) is at least
  2 m ahead of b's front bumper (the IDM jam distance, the bench's near-miss distance). A single
  node over the whole trace ("always"); not a rule the bench judges b by; monitored so that a
  reward spec can pay it, e.g. as a cost when b is trained (issue 21, stop 40).
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
chart:
  node: GAP
  view: >-
    (not (overlaps(b, right_band) and overlaps(a, right_band) or overlaps(b, left_band) and overlaps(a, left_band)) or a.x - b.x < 4.5 or a.x - b.x - 4.5 >= 2) and (not (overlaps(b, right_band) and overlaps(c, right_band) or overlaps(b, left_band) and overlaps(c, left_band)) or c.x - b.x < 4.5 or c.x - b.x - 4.5 >= 2)
