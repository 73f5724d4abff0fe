"""The command line: `main.py` and one module per command (parse the arguments, call one function, print the
result). Nothing imports this package but its own __main__."""
