"""The package's exceptions, imported by the modules that raise them (results, journal) without
importing anything else."""


class InvalidResults(Exception):
    """The input is missing or is not a basin results file or journal (exit code 2)."""
