name: example_road
description: >-
  The plugin example of docs/scenarios.md: the car drives on the right lane (rear axle inside it)
  until it is past the goal line at x = 200 m, still on the right lane.
entities: {car: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
chart:
  seq:
    - node: DRIVE
      view: "car.x < 200 and right_lane.y_min < car.y < right_lane.y_max"
    - node: ARRIVED
      view: "car.x >= 200 and right_lane.y_min < car.y < right_lane.y_max"
