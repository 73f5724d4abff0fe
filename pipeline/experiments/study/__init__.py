"""`clothsim study`: plan.py (the runs), task.py (one run in a worker), score.py (errors against the
reference, winners), charts.py, report.py (CSV and markdown), run.py (run_study, run_ablation)."""
