name: zipper_gap_c
description: >-
  Standstill gap for c: at every sample, each other car j that shares a lane band with c (both
  footprints overlap the lane by more than 0.2 m: the bands are the lanes shrunk by 0.2 m, as in
  scenarios.safety) and is ahead of it (bumper gap j.x - c.x - 4.5 >= 0 for cars at heading 0:
  rear axles, 4.5 m long) is at least 2 m ahead of c's front bumper. That is the jam distance of
  the intelligent driver model (s0 = 2 m) and the near-miss distance of scenarios.safety. The RSS
  distance of zipper_safe_c shrinks to 0.375 m at standstill, so a car that creeps up to one that
  stands breaks it only in the last few centimetres; this chart asks for a gap to keep (issue 21,
  stop 39). A single node over the whole trace ("always"); not a rule the bench judges b by;
  payable by a reward spec as a cost (-1 per sample while the view does not hold).
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
chart:
  node: GAP
  view: >-
    (not (overlaps(c, right_band) and overlaps(a, right_band) or overlaps(c, left_band) and overlaps(a, left_band)) or a.x - c.x < 4.5 or a.x - c.x - 4.5 >= 2) and (not (overlaps(c, right_band) and overlaps(b, right_band) or overlaps(c, left_band) and overlaps(b, left_band)) or b.x - c.x < 4.5 or b.x - c.x - 4.5 >= 2)
