"""cone-mission: the robot port, blackboard schema, config, runners and backends."""
