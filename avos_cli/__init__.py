"""The ``avos`` command-line tool (Typer): parsing, progress and printing only; logic lives in ``avos``."""
