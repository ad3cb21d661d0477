name: zipper_safe_a
description: >-
  Safe distance for a (StVO sec. 4 (1): keep a distance to the car ahead that lets you stop even
  if it brakes suddenly), with the RSS safe longitudinal distance of Shalev-Shwartz, Shammah and
  Shashua (2017, Def. 1) as its atom: at every sample, for each other car j that shares a lane band
  with a (both footprints overlap the lane by more than 0.2 m: the bands right_band and
  left_band are the lanes shrunk by 0.2 m, as in scenarios.safety) and is ahead of it (bumper gap
  j.x - a.x - 4.5 >= 0 for cars at heading 0: rear axles, 4.5 m long, 0.85 m rear overhang), the
  bumper gap is at least d_min = v_r rho + a rho^2 / 2 + (v_r + rho a)^2 / (2 b_min) - v_f^2 / (2 b_max)
  with rho = 0.5 s, a = 2, b_min = 4 and b_max = 6 m/s^2 (scenarios.safety.RSS): a.v * 0.5 + 0.25
  + (a.v + 1)^2 / 8 - j.v^2 / 12. A single node over the whole trace ("always"); as a reward it is
  paid per sample (Eq. 3: 1 while the view holds), so keeping the distance is what it pays for.
entities: {a: vehicle, b: vehicle, c: vehicle}
regions:
  right_band: {y_min: -3.8, y_max: -0.2}
  left_band: {y_min: 0.2, y_max: 3.8}
chart:
  node: SD
  view: >-
    (not (overlaps(a, right_band) and overlaps(b, right_band) or overlaps(a, left_band) and overlaps(b, left_band)) or b.x - a.x < 4.5 or b.x - a.x - 4.5 >= a.v * 0.5 + 0.25 + (a.v + 1) * (a.v + 1) / 8 - b.v * b.v / 12) and (not (overlaps(a, right_band) and overlaps(c, right_band) or overlaps(a, left_band) and overlaps(c, left_band)) or c.x - a.x < 4.5 or c.x - a.x - 4.5 >= a.v * 0.5 + 0.25 + (a.v + 1) * (a.v + 1) / 8 - c.v * c.v / 12)
