# A person walking straight at the robot on the robot's own line (y 12.6) down the bundled map's
# north corridor (2 m wide between the walls at y 12.0 and 14.0, from x 9 to about 14.9), at
# 0.3 m/s, and not yielding: the robot must get out of their way. The only room to pass is on
# the north side, 1.15 m between the person and the wall (south of them 0.35 m: too narrow for
# the robot). They walk on out of the corridor into the hall to the west, so they meet the
# robot once.
start: [8.0, 12.6, 0.0]
goal: [15.0, 12.6, 0.0]
obstacles:
  - {circle: [14.5, 12.6, 0.25], path: [[3.0, 12.6]], speed: 0.3}
time_limit: 60
seed: 5
