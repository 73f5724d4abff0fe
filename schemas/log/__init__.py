"""The clothsim log: MCAP with protobuf messages. Writer for `simulate`, reader for everything downstream.

Channels (each stores the FileDescriptorSet of cloth.proto as its schema):
  /scene            clothsim.Scene          once, t = 0
  /cloth/topology   clothsim.ClothTopology  once, t = 0
  /colliders        clothsim.Colliders      once, t = 0 (schema version 3 on): every collider, mesh vertices too
  /cloth/frame      clothsim.ClothFrame     every frame
  /solver/stats     clothsim.SolverStats    every frame
  /colliders/poses  clothsim.ColliderPoses  every frame, only where a collider moves (schema 4)
log_time = publish_time = sim_time in integer nanoseconds. A `clothsim.run` metadata record written on close
says how the run ended. A log without a summary (the writer was killed) is read by scanning its complete
chunks: the "recovered" path.

  format.py    the contract: topics, schema version, run record, frame clock, LogError, array encoders
  writer.py    LogWriter
  batch.py     FrameBatch: the frames the writer holds back, as message bytes, to write several in a row
  background.py  BackgroundLogWriter: the same writer on a thread of its own, beside the solver
  reader.py    LogReader, Topology, LogFrame, open_log
  colliders.py the /colliders message: Collider records, from a scene (older logs) or the message
  checks.py    what the reader checks: indices, array lengths, frame order and clock, finite values
  chunks.py    one chunk read with its CRC checked (reader and recovery share it)
  recovery.py  scanning a log that has no summary
  growing.py   GrowingLog: a log another process is still writing, read as it grows

Callers import from here (`from schemas.log import open_log`), not from the modules.
"""
from schemas.log.background import BackgroundLogWriter
from schemas.log.format import (MAGIC, POSES_KEY, READABLE_VERSIONS, RUN_METADATA, SCHEMA_VERSION, STATS_FIELDS,
                                TOPIC_COLLIDERS, TOPIC_FRAME, TOPIC_POSES, TOPIC_SCENE, TOPIC_STATS, TOPIC_TOPOLOGY,
                                TOPICS, LogContentError, LogError, frame_time_ns)
from schemas.log.growing import GrowingLog
from schemas.log.reader import LogFrame, LogReader, Topology, open_log
from schemas.log.writer import COMPRESSIONS, DEFAULT_COMPRESSION, LogWriter

__all__ = ["BackgroundLogWriter", "COMPRESSIONS", "DEFAULT_COMPRESSION", "MAGIC", "POSES_KEY", "READABLE_VERSIONS",
           "RUN_METADATA", "SCHEMA_VERSION", "STATS_FIELDS", "TOPICS", "TOPIC_COLLIDERS", "TOPIC_FRAME", "TOPIC_POSES",
           "TOPIC_SCENE", "TOPIC_STATS", "TOPIC_TOPOLOGY", "GrowingLog", "LogContentError", "LogError", "LogFrame",
           "LogReader", "LogWriter", "Topology", "frame_time_ns", "open_log"]
