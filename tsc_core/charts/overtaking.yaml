name: overtaking
description: >-
  The overtaking maneuver of the seed paper (Fig. 1, Eq. 2): Ego approaches Other on the right
  lane at least 50 m behind, moves out (left or right lane, still behind), passes on the left
  lane, gets ahead (either lane), and rejoins the right lane at least 50 m ahead. Positions are
  rear-axle centres; lanes as in sec. 4.2 (right lane y in (-4, 0), left lane y in (0, 4)).
entities: {ego: vehicle, other: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
  left_lane: {y_min: 0.0, y_max: 4.0}
chart:
  seq:
    - node: A
      view: "other.x - ego.x > 50 and right_lane.y_min < ego.y < right_lane.y_max"
    - node: B
      view: "other.x - ego.x > 0 and right_lane.y_min < ego.y < left_lane.y_max"
    - node: C
      view: "left_lane.y_min < ego.y < left_lane.y_max"
    - node: D
      view: "other.x - ego.x < 0 and right_lane.y_min < ego.y < left_lane.y_max"
    - node: E
      view: "other.x - ego.x < -50 and right_lane.y_min < ego.y < right_lane.y_max"
