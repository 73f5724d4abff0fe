"""`make bench`: speed figures, printed and written to bench/results.json. Each area is one module with
`run(quick: bool) -> dict`; figures are compared against a baseline measured in the same run."""
