"""The ``avos`` command-line tool (Typer): parsing, progress and printing only; logic lives in ``avos``."""

from pathlib import Path

#: The configs/ folder of the source tree (quick.yaml, pqn.yaml, paper.yaml, ci.yaml).
CONFIGS = Path(__file__).resolve().parent.parent / "configs"
