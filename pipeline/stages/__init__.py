"""The stages: one function each, from arrays and files to arrays and files, no argument parsing and no exit
codes. simulate.run_to_log (scene -> log), info.describe, replay.replay_log (log -> rerun), render.render_log
(log -> images). They import sim, render and schemas; the experiments and the command line import them."""
