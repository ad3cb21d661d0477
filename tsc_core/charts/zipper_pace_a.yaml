name: zipper_pace_a
description: >-
  Keep pace on a free way for a (StVO sec. 3 (2): without good reason, do not drive so slowly
  that the flow of traffic is impeded): zipper_flow_a with 5 m/s in place of 1 m/s. At every
  sample a moves at v >= 5 m/s, or its way is not free (the same three reasons as zipper_flow_a: a
  car in its lane band starting within 30 m ahead of its front bumper, or, in the left lane
  band, the works ahead within 30 m). A crawl on a free road breaks it at every sample, which
  zipper_flow_a (a stop rule) does not see. Not a rule the bench judges b by; payable by a reward
  spec as a cost (-1 per sample while the view does not hold), for the traffic's training.
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  node: PACE
  view: >-
    a.v >= 5 or (overlaps(a, right_band) and overlaps(b, right_band) or overlaps(a, left_band) and overlaps(b, left_band)) and b.x > a.x and b.x - a.x <= 34.5 or (overlaps(a, right_band) and overlaps(c, right_band) or overlaps(a, left_band) and overlaps(c, left_band)) and c.x > a.x and c.x - a.x <= 34.5 or overlaps(a, left_band) and a.x + 3.65 < works.x_max and works.x_min - a.x - 3.65 <= 30
