"""Targeted mutation testing: ``make mutation`` (``python -m tests.mutation``); the mutants
are in :mod:`tests.mutation.mutants`, the runner in ``__main__``. Not part of ``make test``."""
