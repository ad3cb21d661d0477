name: zipper_flow_a
description: >-
  No stop on a free way for a (StVO sec. 3 (2): without good reason, do not drive so slowly that
  the flow of traffic is impeded). At every sample a moves (v >= 1 m/s), or its way is not free:
  another car shares a lane band with it (both footprints overlap the lane by more than 0.2 m: the
  bands are the lanes shrunk by 0.2 m, as in scenarios.safety), reaches further ahead (rear axle
  ahead) and starts within 30 m of a's front bumper (b.x - a.x <= 34.5 for cars at heading 0:
  rear axles, 4.5 m long, 0.85 m rear overhang), or a is in the left lane band with the works
  ahead within 30 m. This is the phantom-stop rule of scenarios.safety.phantom_stops, sample by
  sample (the bench counts a stop of 2 s or more). A single node over the whole trace ("always");
  as a reward it is paid as a cost (-1 per sample while the view does not hold).
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  node: FW
  view: >-
    a.v >= 1 or (overlaps(a, right_band) and overlaps(b, right_band) or overlaps(a, left_band) and overlaps(b, left_band)) and b.x > a.x and b.x - a.x <= 34.5 or (overlaps(a, right_band) and overlaps(c, right_band) or overlaps(a, left_band) and overlaps(c, left_band)) and c.x > a.x and c.x - a.x <= 34.5 or overlaps(a, left_band) and a.x + 3.65 < works.x_max and works.x_min - a.x - 3.65 <= 30
