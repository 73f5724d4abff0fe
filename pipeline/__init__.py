"""The CLI and the stages that join the rest: scene -> sim -> log, log -> rerun, log -> images."""
