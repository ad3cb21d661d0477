name: overtaking_lanes
description: >-
  The overtaking maneuver of the seed paper (Fig. 1, Eq. 2) with the lanes read from the footprint,
  not from the rear axle: Ego's whole footprint is inside the right lane at least 50 m behind
  Other, stays on the road while it moves out, is wholly inside the left lane while it passes, and
  is wholly inside the right lane again at least 50 m ahead. `overtaking` reads a lane from the
  rear-axle centre (y < 0: right lane), so a car that drives along the centre line with its axle
  0.1 m to the right of it passes Other with 0.1 m to spare and completes that chart; it does not
  complete this one. Footprints: 4.5 m x 1.8 m, rear axle 0.85 m from the rear bumper.
entities: {ego: vehicle, other: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
  left_lane: {y_min: 0.0, y_max: 4.0}
  # a box, not a lane band (the bench reads a scenario's lane bands from its charts' lane regions)
  road: {x_min: -100000.0, x_max: 100000.0, y_min: -4.0, y_max: 4.0}
chart:
  seq:
    - node: A
      view: "other.x - ego.x > 50 and inside(ego, right_lane)"
    - node: B
      view: "other.x - ego.x > 0 and inside(ego, road)"
    - node: C
      view: "inside(ego, left_lane)"
    - node: D
      view: "other.x - ego.x < 0 and inside(ego, road)"
    - node: E
      view: "other.x - ego.x < -50 and inside(ego, right_lane)"
