# A slalom of four single cones on the north corridor's centre line of the bundled map
# (map omitted = bundled), 2 m apart, alternating red (keep left) and yellow (keep right):
# cones in a line along the way are single cones, not gates (SPEC section 1), and the
# mission drives them as a weave: south of each red cone, north of each yellow one.
start: [9.2, 13.0, 0.0]
goal: [19.0, 13.0, 0.0]
cones:
  - [11.0, 13.0, red]
  - [13.0, 13.0, yellow]
  - [15.0, 13.0, red]
  - [17.0, 13.0, yellow]
time_limit: 240
seed: 3
