name: lane_change
description: >-
  The walk-through of docs/new-scenario.md. The car starts on the left lane (y > 0) and must be
  wholly on the right lane (its footprint inside -4 < y < 0) before its rear axle passes x = 120 m,
  then stay wholly on it until the rear axle is past the goal line at x = 200 m. Units: metres.
entities: {car: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
chart:
  seq:
    - node: CHANGE
      view: "car.x < 120"
    - node: RIGHT
      view: "car.x < 200 and inside(car, right_lane)"
    - node: ARRIVED
      view: "car.x >= 200 and inside(car, right_lane)"
