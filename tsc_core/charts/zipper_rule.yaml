name: zipper_rule
description: >-
  The zipper rule of the seed paper (Fig. 2a, sec. 3.5) as a premise-consequence chart. Premise:
  cars a and c on the right lane, b on the left lane between them (c.x < b.x < a.x), all at least
  20 m before the construction area "works" that blocks the left lane. Consequence: after a while
  the three are queued on the right lane in the order a, b, c (rear axles at least 5 m apart),
  and, all along, no car's footprint overlaps the works. Positions are rear-axle centres.
  Switching points: the history P must hold on [0, m) and the future (true) on [m, n), so m ranges
  over 1 .. the end of the initial run of P (m < n); the consequence must hold on [m, n) for every
  such m. The earliest m = 1 is the strongest demand: NW on every sample from 1 on (sample 0 is in
  P, which implies NW), and seq(true, Q) on [m, n), i.e. Q holds on a final, uninterrupted segment
  of the trace that starts after m. So the chart says exactly: if a trace starts in the approach
  configuration, no car ever enters the works and the trace ends with the cars queued a, b, c.
  Two consequences of this reading: the premise is anchored at the start of the trace (a trace that
  reaches the approach configuration only later is vacuous; write the history as seq(true, P) for
  "whenever, at any time"), and on a finite trace "after a while" means "by the end": a trace that
  stops before the queue has formed (or after it broke up) violates the rule. Online, the monitor
  reports ACTIVE while the queue is not (yet) formed, SATISFIED while it is, and VIOLATED for good
  once a car has touched the works.
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_lane: {y_min: -4.0, y_max: 0.0}
  left_lane: {y_min: 0.0, y_max: 4.0}
  works: {x_min: 300.0, x_max: 360.0, y_min: 0.0, y_max: 4.0}
chart:
  premise:
    history:
      node: P
      view: >-
        right_lane.y_min < a.y < right_lane.y_max and right_lane.y_min < c.y < right_lane.y_max
        and left_lane.y_min < b.y < left_lane.y_max and c.x < b.x < a.x and a.x < works.x_min - 20
    future: {true: {}}
  consequence:
    concurrent:
      - seq:
          - {true: {}}
          - node: Q
            view: >-
              right_lane.y_min < a.y < right_lane.y_max and right_lane.y_min < b.y < right_lane.y_max
              and right_lane.y_min < c.y < right_lane.y_max and b.x < a.x - 5 and c.x < b.x - 5
      - node: NW
        view: "not overlaps(a, works) and not overlaps(b, works) and not overlaps(c, works)"
