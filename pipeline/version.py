"""clothsim's own version, looked up only when asked for (importlib.metadata costs a command 25 ms)."""


def clothsim_version() -> str:
    try:
        from importlib.metadata import version
        return version("clothsim")
    except Exception:
        return "unknown"
