"""Many runs at once: sweeps of scene parameters (sweep/), the integrators' study (study/), and where their
tasks run (executors.py on local worker processes, workers.py, or an existing Dask scheduler). They call the
stages; the command line calls them."""
