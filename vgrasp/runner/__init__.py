"""Batch runs shared by sweeps and shooting trials: a resumable SQLite results store and executors.

Typical use (a CLI)::

    from vgrasp.runner import RunStore, Task, make_executor, progress_bar, run_tasks

    tasks = [Task(f"obj/{name}/{i:04d}", evaluate, (name, i, cfg)) for ...]
    with RunStore.open(out_dir, manifest, command=sys.argv, fresh=args.fresh) as store, \\
            make_executor(args.workers, args.scheduler, initializer=init) as executor, \\
            progress_bar("sweep", enabled=not args.json) as update:
        report = run_tasks(store, tasks, executor, progress=update)
        results = store.results()          # ordered by key: identical for every executor

``vgrasp ... --status DIR`` → :func:`read_status`. See ``docs/runner.md``.
"""
from .executors import (TARGET_TASK_S, DaskExecutor, Executor, Outcome, PoolExecutor, RunReport,
                        SerialExecutor, Task, TaskError, batch, batch_size_for, batch_tasks,
                        check_scheduler_address, default_workers, execute, make_executor,
                        map_items, release_worker_resources, run_tasks, unbatch, worker_resource)
from .progress import progress_bar
from .store import (SCHEMA_VERSION, STORE_FILENAME, RunStore, TaskRow, canonical_json,
                    manifest_hash, read_status)

__all__ = [
    "RunStore", "TaskRow", "canonical_json", "manifest_hash", "read_status", "STORE_FILENAME",
    "SCHEMA_VERSION",
    "Task", "Outcome", "execute", "Executor", "SerialExecutor", "PoolExecutor", "DaskExecutor",
    "make_executor", "run_tasks", "RunReport", "TaskError", "check_scheduler_address",
    "default_workers", "worker_resource", "release_worker_resources",
    "batch", "batch_size_for", "batch_tasks", "map_items", "unbatch", "TARGET_TASK_S",
    "progress_bar",
]
