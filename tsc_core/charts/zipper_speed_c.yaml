name: zipper_speed_c
description: >-
  Speed limit for c at the road works (StVO sec. 41, sign 274: road works are commonly signed at
  60 km/h): at every sample c drives at most 16.67 m/s (60 km/h). A single node over the whole
  trace ("always"); as a reward it is paid as a cost (-1 per sample while c is too fast), so that a
  chart reward paid on reaching the works earlier cannot be bought by racing. Not a default reward
  term and not observed (the role observes its own speed).
entities: {a: vehicle, b: vehicle, c: vehicle}
chart:
  node: SL
  view: "c.v <= 16.67"
