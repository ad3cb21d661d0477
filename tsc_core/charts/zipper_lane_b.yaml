name: zipper_lane_b
description: >-
  b keeps to its lane: at every sample, b's rear axle is within 0.5 m of a lane centre (the
  right lane's at y = -2 m or the left lane's at y = 2 m), i.e. b drives in a lane, not on or near
  the lane line (StVO sec. 7: lane markings are crossed to change lanes, not driven on). A lane
  change breaks it for the second or two the car takes to cross from one band to the other. A
  single node over the whole trace ("always"); not a rule the bench judges b by (zipper_rule
  reads b's lane from its rear axle alone, so a b whose axle is just right of the line is "in the
  right lane" while its footprint still reaches the works); monitored so that a reward spec can
  pay it as a cost when b is trained (issue 21, stop 40).
entities: {b: vehicle}
chart:
  node: LANE
  view: -2.5 < b.y < -1.5 or 1.5 < b.y < 2.5
