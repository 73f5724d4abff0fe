"""`clothsim sweep`: spec.py (what a sweep is, presets), plan.py (variants named by content, the tasks),
task.py (one task in a worker), report.py (the table and the sheet), run.py (run_sweep)."""
