# The bundled default mission (`cone-mission sim` without a scenario), on the bundled map
# (planning/data/default_map.yaml: 30 x 15 m, origin at its lower-left corner).
# From the west hall through the north corridor and down the east link:
#   gate 1 across the north corridor (legal eastwards), a box against its south wall,
#   a single yellow cone (keep it on the right), a moving obstacle crossing the corridor
#   from the bay, gate 2 (eastwards), gate 3 across the east link (legal southwards),
#   and one sensed kidnap back into the hall.
# Format: shared/SPEC.md section 2 (yaw in degrees, counter-clockwise from +x).
start: [3.5, 12.0, 0.0]
goal: [27.95, 7.0, -90.0]
cones:
  - [11.0, 13.5, red]        # gate 1, north side = left going east
  - [11.0, 12.5, yellow]
  - [18.0, 12.7, yellow]     # single cone: keep on the right (pass north of it)
  - [24.5, 13.45, red]       # gate 2
  - [24.5, 12.55, blue]
  - [28.65, 10.3, orange]    # gate 3, east side = left going south
  - [27.25, 10.3, yellow]
obstacles:
  - {box: [13.0, 12.0, 13.5, 12.5]}                                   # static, unknown to the map
  - {circle: [20.5, 11.4, 0.25], path: [[20.5, 12.9]], speed: 0.25}   # moving, bay <-> corridor
kidnaps:
  - {at: 40.0, to: [4.5, 9.5, 90.0], sensed: true, lift_s: 3.0}
time_limit: 600
seed: 7
