# DIEM corridors (../shared/maps/diem_map.yaml, not shipped): the seed's mission from
# (-19.5, 0.0) to (11.8, -9.81) with the gates of diem_gates.yaml (north corridor eastwards,
# south corridor eastwards, a single yellow cone on the north corridor's centre line) and a
# SILENT kidnap: at 45 s, after gate 1, the robot is moved without the kidnap flag into the
# cross hall (clearance 2.2 m there), facing south-east. Nothing tells the tree but the
# localization health; the goal stays legally reachable through gates 2 and 3.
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
kidnaps:
  - {at: 45.0, to: [-2.5, -3.0, -45.0], sensed: false}
time_limit: 900
seed: 13
