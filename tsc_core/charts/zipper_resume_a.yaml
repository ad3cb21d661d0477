name: zipper_resume_a
description: >-
  Drive on past the works for a (StVO sec. 3 (2): without good reason, do not drive so slowly
  that the flow of traffic is impeded): once a's front bumper is at or past the start of the works
  (a.x + 3.65 >= works.x_min for cars at heading 0: rear axles, front bumper 3.65 m ahead), a
  drives at least 8 m/s (about 30 km/h), or its way is not free, as in zipper_flow_a: another car
  shares a lane band with it (both footprints overlap the lane by more than 0.2 m), reaches further
  ahead (rear axle ahead) and starts within 30 m of a's front bumper (b.x - a.x <= 34.5), or a is
  in the left lane band with the works ahead within 30 m. Before the works it asks nothing (a car
  may slow down to let another merge). A single node over the whole trace ("always"); as a reward
  it is paid as a cost (-1 per sample while the view does not hold). Not a default reward term and
  not observed.
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  node: RS
  view: >-
    a.x + 3.65 < works.x_min or a.v >= 8 or (overlaps(a, right_band) and overlaps(b, right_band) or overlaps(a, left_band) and overlaps(b, left_band)) and b.x > a.x and b.x - a.x <= 34.5 or (overlaps(a, right_band) and overlaps(c, right_band) or overlaps(a, left_band) and overlaps(c, left_band)) and c.x > a.x and c.x - a.x <= 34.5 or overlaps(a, left_band) and a.x + 3.65 < works.x_max and works.x_min - a.x - 3.65 <= 30
