"""Sweeps: a grid of runs (task × source × learner × ACS × navigation × seed) in parallel.

Each run's record is written atomically to ``OUT/runs/<run id>/record.json`` by the driver as
soon as the run finishes, so a sweep killed at any moment leaves only complete records; a
restarted sweep skips runs whose valid record already exists (and removes temporary files a
kill left behind). After the grid, ``OUT/summary.csv`` (mean, std and 95 % CI of average
incremental and final accuracy per configuration) and ``OUT/accuracy.png`` are written.

Backends: ``process`` (``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start
method, one thread per worker) and ``ray`` (an optional extra; ``--address`` of a cluster). On
Ray a run whose worker or node dies is retried on another node (``ray_retries`` times); a run
that still cannot finish is reported as lost and the next sweep over the same ``OUT`` runs it
again.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import importlib
import importlib.util
import multiprocessing
import os
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeAlias

from fiasco_sim.errors import FiascoError
from fiasco_sim.experiment.aggregate import summary_rows, write_summary_csv
from fiasco_sim.experiment.record import RECORD_NAME, read_record, write_record
from fiasco_sim.storage import write_json

if TYPE_CHECKING:
    from fiasco_sim.experiment.record import JsonObject, Record

DEFAULT_RUNNER = "fiasco_sim.experiment.runner:execute"
BACKENDS = ("process", "ray")
#: How often Ray reruns a run whose worker process or node died (Ray's own default for tasks).
DEFAULT_RAY_RETRIES = 3
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: task, labels, seed and extra ``--set`` overrides."""

    task: str
    learner: str
    acs: str
    nav: str
    seed: int
    source: str = "dataset"
    overrides: tuple[str, ...] = ()

    @property
    def run_id(self) -> str:
        """A file-name-safe id unique within a sweep."""
        stem = Path(self.task).stem if self.task.endswith(".toml") else self.task
        parts = [stem, self.source, self.learner, self.acs, self.nav, f"s{self.seed}"]
        return _SAFE.sub("_", "-".join(parts))

    def labels(self) -> dict[str, str]:
        return {"learner": self.learner, "acs": self.acs, "nav": self.nav, "source": self.source}


@dataclass
class SweepResult:
    """What a sweep did: run ids completed now, skipped (already done), failed (with messages)."""

    out: Path
    completed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    stale: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    summary_csv: Path | None = None
    accuracy_png: Path | None = None
    collected_png: Path | None = None


def plan_runs(
    task: str,
    *,
    learners: Sequence[str],
    acs: Sequence[str],
    navs: Sequence[str],
    seeds: Sequence[int],
    sources: Sequence[str] = ("dataset",),
    overrides: Sequence[str] = (),
) -> list[RunSpec]:
    """The grid, in a fixed order; learner/strategy pairs that cannot work are left out
    (``redistrict`` needs the batch SVM)."""
    from fiasco_sim.experiment.config import compatible

    if not seeds:
        raise FiascoError("a sweep needs at least one seed")
    runs = []
    for source in sources:
        for learner in learners:
            for strategy in acs:
                if not compatible(learner, strategy):
                    continue
                for nav in navs:
                    for seed in seeds:
                        runs.append(
                            RunSpec(
                                task, learner, strategy, nav, int(seed), source, tuple(overrides)
                            )
                        )
    if not runs:
        raise FiascoError(
            "the sweep grid is empty: no learner/strategy pair is compatible (redistrict needs svm)"
        )
    return runs


def record_dir(out: Path, spec: RunSpec) -> Path:
    return Path(out) / "runs" / spec.run_id


def _spec_dict(spec: RunSpec) -> JsonObject:
    return {
        "task": spec.task,
        **spec.labels(),
        "seed": spec.seed,
        "overrides": list(spec.overrides),
    }


def _matches(record: Record, spec: RunSpec) -> bool:
    """A record belongs to ``spec`` only if it was made for exactly this spec (overrides too)."""
    return record.get("run_spec") == _spec_dict(spec)


#: The config a spec resolves to with the code now, as its record stores it (``record["config"]``).
CurrentConfig: TypeAlias = "Callable[[RunSpec], JsonObject]"


def finished_record(
    out: Path, spec: RunSpec, current_config: CurrentConfig | None = None
) -> Record | None:
    """The valid record of ``spec`` already in ``out`` (``None``: the run must (re)run).

    With ``current_config``, a record whose config differs from the one the spec resolves to now
    (a default changed since it was made) is not finished either, so a resumed sweep reruns it
    instead of mixing two settings in one table."""
    record = read_record(record_dir(out, spec) / RECORD_NAME)
    if record is None or not _matches(record, spec) or not _current(record, spec, current_config):
        return None
    return record


def _current(record: Record, spec: RunSpec, current_config: CurrentConfig | None) -> bool:
    """Whether ``record`` was made under the config ``spec`` resolves to now (no check: yes)."""
    return current_config is None or record.get("config") == current_config(spec)


def remove_partial_files(out: Path) -> list[Path]:
    """Delete temporary files that a killed sweep left (``.record.json.*.tmp.json`` …)."""
    removed = []
    runs = Path(out) / "runs"
    if runs.is_dir():
        for tmp in runs.glob("*/.*.tmp*"):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    for tmp in Path(out).glob(".*.tmp*"):
        tmp.unlink(missing_ok=True)
        removed.append(tmp)
    return removed


def resolve_runner(name: str) -> Callable[[RunSpec, Path | None], Record]:
    """Import ``module:function`` (a run function taking (spec, run_dir) and returning a record)."""
    module_name, _, attr = name.partition(":")
    try:
        # the run function is named by a string (``--runner module:function``): looked up by name
        fn: Callable[[RunSpec, Path | None], Record] = getattr(
            importlib.import_module(module_name), attr
        )
        return fn
    except (ImportError, AttributeError) as exc:
        raise FiascoError(f"cannot import run function {name!r}: {exc}") from None


#: Thread settings of every worker: one thread each, so workers do not oversubscribe.
WORKER_THREAD_VARS = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "LP_NUM_THREADS",
    "FIASCO_THREADS",
)


def _init_worker(threads: int) -> None:
    """Worker set-up (before torch/mujoco import): ``threads`` threads each."""
    for var in WORKER_THREAD_VARS:
        os.environ[var] = str(threads)


def _execute(runner: str, spec: RunSpec, run_dir: str | None) -> Record:
    fn = resolve_runner(runner)
    return fn(spec, Path(run_dir) if run_dir else None)


def run_sweep(
    runs: Sequence[RunSpec],
    out: str | Path,
    *,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
    runner: str = DEFAULT_RUNNER,
    progress: bool = True,
    check: Callable[[RunSpec], object] | None = None,
    ray_retries: int = DEFAULT_RAY_RETRIES,
    current_config: CurrentConfig | None = None,
) -> SweepResult:
    """Run every spec of ``runs`` not already finished in ``out``, then summarise all of them.

    ``check`` (e.g. the runner's config resolution) is applied to every spec before anything is
    started or written, so a bad grid fails with one error and leaves ``out`` untouched.
    ``ray_retries``: how often the ray backend reruns a run whose worker or node died (an
    exception raised by the run itself is never retried: it would fail the same way).
    ``current_config`` (the runner's config resolution): a record made under another config is
    rerun, and listed in ``stale`` (:func:`finished_record`).
    """
    from tqdm import tqdm

    if backend not in BACKENDS:
        raise FiascoError(
            f"unknown sweep backend {backend!r}; choose one of: {', '.join(BACKENDS)}"
        )
    if not isinstance(workers, int) or workers < 1:
        raise FiascoError(f"--workers must be a positive integer, got {workers!r}")
    if isinstance(ray_retries, bool) or not isinstance(ray_retries, int) or ray_retries < 0:
        raise FiascoError(f"--ray-retries must be an integer >= 0, got {ray_retries!r}")
    if backend == "ray" and importlib.util.find_spec("ray") is None:
        raise FiascoError(
            "the ray backend needs Ray: pip install 'fiasco-sim[ray]' (an optional extra)"
        )
    ids = [s.run_id for s in runs]
    if len(set(ids)) != len(ids):
        raise FiascoError("the sweep grid has duplicate runs (repeated seeds or strategies?)")
    if check is not None:
        for spec in runs:
            check(spec)
    resolve_runner(runner)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_partial_files(out)
    write_json(
        out / "sweep.json",
        {"runner": runner, "runs": [{"run_id": s.run_id, **_spec_dict(s)} for s in runs]},
    )

    if current_config is not None:
        current_config = functools.cache(current_config)  # the resume and the summary both ask
    result = SweepResult(out=out)
    todo = []
    for spec in runs:
        record = finished_record(out, spec)
        if record is not None and _current(record, spec, current_config):
            result.skipped.append(spec.run_id)
        else:
            if record is not None:
                result.stale.append(spec.run_id)
            todo.append(spec)

    bar = tqdm(
        total=len(runs), initial=len(result.skipped), desc="sweep", unit="run", disable=not progress
    )

    def finish(spec: RunSpec, record: Record | None, error: BaseException | None) -> None:
        if error is not None:
            result.failed[spec.run_id] = f"{type(error).__name__}: {error}".splitlines()[0]
        else:
            assert record is not None
            stamped: Record = {**record, "run_spec": _spec_dict(spec)}
            write_record(record_dir(out, spec), stamped)
            result.completed.append(spec.run_id)
        bar.update(1)

    try:
        if todo and backend == "ray":
            _run_ray(todo, runner, address, workers, ray_retries, finish)
        elif workers == 1 or not todo:
            for spec in todo:
                try:
                    record = _execute(runner, spec, str(record_dir(out, spec)))
                except Exception as exc:  # one failed run must not lose the others
                    finish(spec, None, exc)
                else:
                    finish(spec, record, None)
        else:
            ctx = multiprocessing.get_context("spawn")
            with cf.ProcessPoolExecutor(
                max_workers=min(workers, len(todo)),
                mp_context=ctx,
                initializer=_init_worker,
                initargs=(1,),
            ) as pool:
                futures = {
                    pool.submit(_execute, runner, spec, str(record_dir(out, spec))): spec
                    for spec in todo
                }
                for fut in cf.as_completed(futures):
                    spec = futures[fut]
                    failure = fut.exception()
                    finish(spec, None if failure else fut.result(), failure)
    finally:
        bar.close()

    summarise(out, runs, result, current_config)
    return result


def _ray_env_vars() -> dict[str, str]:
    """What a Ray worker needs from this process's environment: one thread per task, and the
    project's settings (dataset root, cache) and import path, which a cluster's workers do not
    inherit."""
    env = {var: "1" for var in WORKER_THREAD_VARS}
    for var, value in os.environ.items():
        if (var.startswith("FIASCO_") and var not in env) or var == "PYTHONPATH":
            env[var] = value
    return env


def _run_ray(
    todo: Sequence[RunSpec],
    runner: str,
    address: str | None,
    workers: int,
    retries: int,
    finish: Callable[[RunSpec, Record | None, BaseException | None], None],
) -> None:
    """Run ``todo`` as Ray tasks (one CPU each). Without ``address`` this starts a local Ray
    instance with ``workers`` CPUs and shuts it down afterwards; records come back to this
    process, which writes them, so resuming works exactly as with the process backend.

    A task whose worker or node dies is resubmitted by Ray up to ``retries`` times, on any node
    with a free CPU; the results are taken as they finish (``ray.wait``), so a lost node delays
    only its own runs. A run that fails anyway is handed to ``finish`` with its cause.
    """
    import ray

    if ray.is_initialized():
        raise FiascoError(
            "Ray is already initialised in this process; run the sweep in a fresh process"
        )
    runtime_env = {"env_vars": _ray_env_vars()}
    try:
        if address is None:
            ray.init(
                address=address,
                runtime_env=runtime_env,
                log_to_driver=False,
                num_cpus=workers,
                include_dashboard=False,
            )
        else:
            ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address!r}" if address else "a local Ray instance"
        raise FiascoError(f"could not start or reach {where}: {str(exc).splitlines()[0]}") from exc
    try:
        remote = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False)(_execute)
        pending = {remote.remote(runner, spec, None): spec for spec in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            spec = pending.pop(ref)
            try:
                record = ray.get(ref)
            except Exception as exc:  # one failed run must not lose the others
                finish(spec, None, _ray_failure(exc, retries))
            else:
                finish(spec, record, None)
    finally:
        ray.shutdown()


class RunLost(FiascoError):
    """A run that Ray could not finish because its worker or node kept dying."""


def _ray_failure(exc: BaseException, retries: int) -> BaseException:
    """What went wrong with a Ray task, said plainly: the run's own exception (not Ray's
    wrapper around it), or that the run was lost with its worker or node."""
    import ray.exceptions

    if isinstance(exc, ray.exceptions.RayTaskError):
        cause = exc.cause
        return cause if isinstance(cause, BaseException) else exc
    if isinstance(
        exc,
        (
            ray.exceptions.WorkerCrashedError,
            ray.exceptions.NodeDiedError,
            ray.exceptions.LocalRayletDiedError,
            ray.exceptions.ObjectLostError,
            ray.exceptions.OutOfMemoryError,
        ),
    ):
        tries = f"{retries + 1} tries" if retries else "1 try (no retries)"
        return RunLost(
            f"lost with its Ray worker or node ({type(exc).__name__}) after {tries}; "
            "rerun the sweep to run it again"
        )
    return exc


def collect_records(
    out: Path, runs: Iterable[RunSpec] | None = None, current_config: CurrentConfig | None = None
) -> list[Record]:
    """Valid records of ``runs`` in ``out`` (all records under ``out`` when ``runs`` is None;
    ``current_config`` as for :func:`finished_record`)."""
    out = Path(out)
    if runs is None:
        records = [read_record(p) for p in sorted(out.rglob(RECORD_NAME))]
    else:
        records = [finished_record(out, s, current_config) for s in runs]
    return [r for r in records if r is not None]


def summarise(
    out: Path,
    runs: Sequence[RunSpec] | None,
    result: SweepResult | None = None,
    current_config: CurrentConfig | None = None,
) -> SweepResult:
    """Write ``summary.csv``, ``accuracy.png`` and ``collected.png`` for the finished runs of the
    grid (``current_config``: leave out records made under another config)."""
    from fiasco_sim.experiment.plots import accuracy_figure, collected_figure

    result = result or SweepResult(out=Path(out))
    records = collect_records(out, runs, current_config)
    if not records:
        return result
    result.summary_csv = write_summary_csv(Path(out) / "summary.csv", summary_rows(records))
    units = {r["curve"]["x_unit"] for r in records}
    plotted = [r for r in records if r["curve"]["x_unit"] == sorted(units)[0]]
    result.accuracy_png = accuracy_figure(
        plotted, Path(out) / "accuracy.png", title=plotted[0]["task"]
    )
    if any("classes_collected" in r["curve"] for r in plotted):
        result.collected_png = collected_figure(
            plotted, Path(out) / "collected.png", title=plotted[0]["task"]
        )
    return result


def parse_list(text: str, choices: Sequence[str], what: str) -> list[str]:
    """``all`` or a comma list, each a member of ``choices`` (one-line error otherwise)."""
    if text.strip() == "all":
        return list(choices)
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise FiascoError(f"empty {what} list")
    for item in items:
        if item not in choices:
            raise FiascoError(
                f"unknown {what} {item!r}; choose one of: {', '.join(choices)} (or all)"
            )
    return items
