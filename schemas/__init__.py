"""The contracts between stages: the scene format (JSON Schema) and the log format (protobuf in MCAP)."""
