name: overtaking_lane_ego
description: >-
  Ego keeps to a lane: at every sample, Ego's rear axle is within 0.5 m of a lane centre (the
  right lane's at y = -2 m or the left lane's at y = 2 m), i.e. it drives in a lane, not on or
  near the lane line (StVO sec. 7: lane markings are crossed to change lanes, not driven on). A
  lane change breaks it for the second or two the car takes to cross. A single node over the
  whole trace ("always"); not a rule the bench judges Ego by; monitored so that a reward spec can
  pay it as a cost (issue 21, stop 40), as zipper_lane_b does for the zipper's b.
entities: {ego: vehicle}
chart:
  node: LANE
  view: -2.5 < ego.y < -1.5 or 1.5 < ego.y < 2.5
