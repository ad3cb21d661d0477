name: zipper_pace_b
description: >-
  Keep pace on a free way for b, zipper_pace_a's definition with b as the driver (StVO sec. 3 (2):
  without good reason, do not drive so slowly that the flow of traffic is impeded): at every sample
  b moves at v >= 5 m/s, or its way is not free: a car (a or c) in its lane band starting within
  30 m ahead of its front bumper (rear axles within 34.5 m: 4.5 m of car), or, in the left lane
  band, the works ahead within 30 m (where b may wait for a gap to merge). A b that stands in the
  middle of a free road breaks it at every sample. Not a rule the bench judges b by; monitored so
  that a reward spec can pay it as a cost when b is trained (issue 21, stop 40).
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  node: PACE
  view: >-
    b.v >= 5 or (overlaps(b, right_band) and overlaps(a, right_band) or overlaps(b, left_band) and overlaps(a, left_band)) and a.x > b.x and a.x - b.x <= 34.5 or (overlaps(b, right_band) and overlaps(c, right_band) or overlaps(b, left_band) and overlaps(c, left_band)) and c.x > b.x and c.x - b.x <= 34.5 or overlaps(b, left_band) and b.x + 3.65 < works.x_max and works.x_min - b.x - 3.65 <= 30
