"""Task files (``tasks/*.toml``) for users and commands: ``load_task`` -> a frozen ``Task``.

The task schema is :mod:`fiasco_sim.experiment.task` (a task names every stage's config, so it
sits in the experiment layer); this module re-exports it at the top of the stack, beside the
CLI, so ``from fiasco_sim.task import load_task`` keeps working. Nothing inside the package
imports this module (the import-linter layers contract in pyproject.toml checks that).
"""

from fiasco_sim.experiment.task import (
    SECTIONS,
    TOP_LEVEL_KEYS,
    Task,
    check_sets_something,
    load_task,
    task_from_mapping,
    task_path,
)

__all__ = [
    "SECTIONS",
    "TOP_LEVEL_KEYS",
    "Task",
    "check_sets_something",
    "load_task",
    "task_from_mapping",
    "task_path",
]
