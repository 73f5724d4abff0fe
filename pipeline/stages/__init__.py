"""The stages: one function each, from arrays and files to arrays and files, no argument parsing and no exit
codes. simulate.run_to_log (scene -> log), info.describe, replay.replay_log (log -> rerun), render.render_log
(log -> images); live_view.LiveView (a run -> rerun as it runs), replay_follow.follow_log (a growing log -> rerun).
Every file they write goes through outputs.py: a side name of the process's own, renamed over the target when
complete. They import sim, render and schemas; the experiments and the command line import them."""
