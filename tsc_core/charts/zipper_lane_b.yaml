name: zipper_lane_b
description: >-
  b keeps to a lane: at every sample, b's footprint lies wholly inside the right lane or wholly
  inside the left lane, i.e. it does not ride on the lane line (StVO sec. 7: lane markings are
  crossed to change lanes, not driven on). A lane change breaks it for the second or two the
  footprint takes to cross the line. A single node over the whole trace ("always"); not a rule the
  bench judges b by (zipper_rule reads b's lane from its rear axle); monitored so that a reward
  spec can pay it as a cost when b is trained (issue 21, stop 40): a b whose rear axle is in the
  right lane but whose footprint still overlaps the left one (and the works) pays for every
  sample until it has moved over.
entities: {b: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
  left_lane: {y_min: 0.0, y_max: 4.0}
chart:
  node: LANE
  view: inside(b, right_lane) or inside(b, left_lane)
