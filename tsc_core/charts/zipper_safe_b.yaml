name: zipper_safe_b
description: >-
  Safe distance for b, zipper_safe_a's definition with b as the follower: at every sample, for
  each other car j (a, c) that shares a lane band with b (both footprints overlap the lane by more
  than 0.2 m: the bands are the lanes shrunk by 0.2 m, as in scenarios.safety) and is ahead of it
  (bumper gap j.x - b.x - 4.5 >= 0 for cars at heading 0), the bumper gap is at least the RSS
  safe longitudinal distance b.v * 0.5 + 0.25 + (b.v + 1)^2 / 8 - j.v^2 / 12 (rho = 0.5 s, a = 2,
  b_min = 4, b_max = 6 m/s^2: scenarios.safety.RSS). A single node over the whole trace
  ("always"); not a rule the bench judges b by (b is the role under test: the verdict is
  zipper_rule's); monitored so that a reward spec can pay it, e.g. as a cost when b is trained
  (issue 21, stop 40).
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
chart:
  node: SD
  view: >-
    (not (overlaps(b, right_band) and overlaps(a, right_band) or overlaps(b, left_band) and overlaps(a, left_band)) or a.x - b.x < 4.5 or a.x - b.x - 4.5 >= b.v * 0.5 + 0.25 + (b.v + 1) * (b.v + 1) / 8 - a.v * a.v / 12) and (not (overlaps(b, right_band) and overlaps(c, right_band) or overlaps(b, left_band) and overlaps(c, left_band)) or c.x - b.x < 4.5 or c.x - b.x - 4.5 >= b.v * 0.5 + 0.25 + (b.v + 1) * (b.v + 1) / 8 - c.v * c.v / 12)
