# DIEM corridors (../shared/maps/diem_map.yaml, not shipped): the seed's mission with a
# reversed gate (a one-way door, legal westwards) across the north corridor, the first
# corridor of the shortest way. The detour exists: back through the west hall and east
# along the south-west corridor (a legal gate there), then the south corridor to the goal.
# Cross-sections on the map: north corridor y -0.95..1.23 at x = -12.5, south-west
# corridor y -10.1..-7.9 at x = -12.5.
map: ../../../../shared/maps/diem_map.yaml
start: "-19.5, 0.0, TurtleBot4Directions.NORTH"
goal: "11.8, -9.81, TurtleBot4Directions.NORTH"
cones:
  - [-12.5, -0.46, red]       # reversed gate: red on the SOUTH side, legal westwards only
  - [-12.5, 0.74, yellow]
  - [-12.5, -8.4, red]        # legal gate on the detour, eastwards
  - [-12.5, -9.6, yellow]
time_limit: 900
seed: 12
