# A person walking straight at the robot down the bundled map's north corridor (2 m wide between
# the walls at y 12.0 and 14.0, from x 9 to about 14.9), at 0.3 m/s (the bench's fastest), on a
# line 0.7 m to the north of the robot's, which leaves 1.05 m of passing room between them and
# the south wall (the bench leaves 0.8 m). They walk on out of the corridor into the hall to the
# west, so they meet the robot once.
start: [8.0, 12.6, 0.0]
goal: [15.0, 12.6, 0.0]
obstacles:
  - {circle: [14.5, 13.3, 0.25], path: [[3.0, 13.3]], speed: 0.3}
time_limit: 60
seed: 3
