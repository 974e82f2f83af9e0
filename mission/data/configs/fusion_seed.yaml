# Mission settings for trying the seed's waypoint averaging in the simulator:
#   cone-mission sim --config mission/data/configs/fusion_seed.yaml
#   cone-mission bench --scenarios 50 --seed 1 --config mission/data/configs/fusion_seed.yaml
# start and goal come from the scenario; every other key as in the README's mission YAML.
waypoints:
  fusion: seed
