# A person crossing the bundled map's north corridor (2 m wide) ahead of the robot, back and
# forth between the north wall and a point that leaves 0.8 m free before the south wall.
start: [8.0, 12.6, 0.0]
goal: [16.5, 12.6, 0.0]
obstacles:
  - {circle: [12.0, 13.6, 0.25], path: [[12.0, 13.03]], speed: 0.3}
time_limit: 300
seed: 3
