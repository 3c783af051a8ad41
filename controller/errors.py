"""Error types the command line maps to exit codes."""


class InputError(ValueError):
    """Invalid user input (scenario file, option, override): exit code 2."""


class SimulationError(RuntimeError):
    """SUMO refused or failed to run the scenario: exit code 1."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C (``rampctl`` installs the handler): exit code 143."""
