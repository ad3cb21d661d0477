name: zipper_script
description: >-
  Script knowledge for the zipper rule (seed paper Fig. 2b): the approach P of the rule, then three
  concurrent sequences, then the final node Q of the rule's consequence (queued a, b, c on the right
  lane). A: a before the works start (A1), then past it (A2). B: lane change between a and c (B1: b
  anywhere on the road, c.x < b.x < a.x), in the queue on the right lane (B2), still in the queue
  with its front (b.x + 4; the front bumper is 3.65 m ahead of the rear axle) before the works start
  (B3: the lane change is finished before the area), then past the start (B4). C: c before (C1),
  then past the works start (C2). "Passed the start" is the front (x + 4) at or beyond works.x_min,
  so each "before" node ends exactly where its "passed" node begins.
  Form: Fig. 2b literally, seq(P, concurrent(SA, SB, SC), Q). (Until the monitors explored the
  automaton lazily, this file stated the equivalent seq(concurrent(seq(P, true), SA, SB, SC), Q):
  P implies A1, B1 and C1 and excludes A2, B2 and C2, so the first segments of SA, SB and SC can be
  stretched back over P; the two differ only on traces where a car jumps from P, 20 m before the
  works, past the works start in one sample. tests/test_lazy_monitor.py checks that they agree.)
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
  left_lane: {y_min: 0.0, y_max: 4.0}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  seq:
    - node: P
      view: >-
        right_lane.y_min < a.y < right_lane.y_max and right_lane.y_min < c.y < right_lane.y_max
        and left_lane.y_min < b.y < left_lane.y_max and c.x < b.x < a.x and a.x < works.x_min - 20
    - concurrent:
        - seq:
            - node: A1
              view: "right_lane.y_min < a.y < right_lane.y_max and a.x + 4 < works.x_min"
            - node: A2
              view: "right_lane.y_min < a.y < right_lane.y_max and a.x + 4 >= works.x_min"
        - seq:
            - node: B1
              view: "right_lane.y_min < b.y < left_lane.y_max and c.x < b.x < a.x"
            - node: B2
              view: "right_lane.y_min < b.y < right_lane.y_max and c.x < b.x < a.x"
            - node: B3
              view: "right_lane.y_min < b.y < right_lane.y_max and c.x < b.x < a.x and b.x + 4 < works.x_min"
            - node: B4
              view: "right_lane.y_min < b.y < right_lane.y_max and c.x < b.x < a.x and b.x + 4 >= works.x_min"
        - seq:
            - node: C1
              view: "right_lane.y_min < c.y < right_lane.y_max and c.x + 4 < works.x_min"
            - node: C2
              view: "right_lane.y_min < c.y < right_lane.y_max and c.x + 4 >= works.x_min"
    - node: Q
      view: >-
        right_lane.y_min < a.y < right_lane.y_max and right_lane.y_min < b.y < right_lane.y_max
        and right_lane.y_min < c.y < right_lane.y_max and b.x < a.x - 5 and c.x < b.x - 5
