# DIEM corridors (../shared/maps/diem_map.yaml, not shipped): the seed's mission from
# (-19.5, 0.0) to (11.8, -9.81), with gates across the corridors on the shortest way
# (north corridor eastwards, down the cross hall, south corridor eastwards), a single
# yellow cone on the north corridor's centre line and a moving obstacle crossing the hall.
# Cross-sections measured on the map: north corridor y -0.85..1.35 at x = -15,
# south corridor y -10.85..-8.65 at x = 4 and -10.85..-8.7 at x = 8.5.
map: ../../../../shared/maps/diem_map.yaml
start: "-19.5, 0.0, TurtleBot4Directions.NORTH"
goal: "11.8, -9.81, TurtleBot4Directions.NORTH"
cones:
  - [-15.0, 0.814, red]       # gate 1 (1.2 m), legal eastwards: red on the north side
  - [-15.0, -0.386, yellow]
  - [-10.0, 0.139, yellow]    # single cone on the centre line: keep it on the right
  - [4.0, -9.186, red]        # gate 2 (1.2 m), legal eastwards
  - [4.0, -10.386, yellow]
  - [8.5, -9.211, orange]     # gate 3 (1.2 m), legal eastwards
  - [8.5, -10.411, blue]
obstacles:
  - {circle: [-2.23, -5.03, 0.25], path: [[-4.77, -7.57]], speed: 0.3}   # across the hall
time_limit: 900
seed: 11
