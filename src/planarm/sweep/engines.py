"""Running a sweep: chunks of scenarios through the batched kernel, here or on Dask.

* ``local``: one chunk after another through :func:`planarm.simulate_batch`
  with ``parallel=True`` (the compiled loop spreads a chunk over this machine's
  cores; ``workers`` sets how many threads).
* ``dask``: chunks are tasks on a Dask distributed cluster, a
  :class:`distributed.LocalCluster` on 127.0.0.1 with ``workers`` single-threaded
  worker processes, or an existing scheduler. Each task runs its chunk with
  ``parallel=False`` (one core per worker thread). A worker lost mid-chunk
  (killed, crashed, out of memory) makes the scheduler run that chunk again
  elsewhere; when the scheduler gives up on it (``KilledWorker``) the client
  submits it again, up to :data:`MAX_ATTEMPTS` times.

Either way the client writes each finished chunk to the database in one
transaction, so an interrupted run loses at most the chunks in flight, and a
scenario's numbers never depend on which chunk, worker or engine computed it.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Generator, Iterable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal


from .. import controllers as ctl
from .._progress import progress_bar
from .._validate import finite_scalar, flag, integer, shown
from ..errors import ConfigError, PlanarmError, SimulationError
from ..model import PlanarArm
from ..uncertainty import Variation
from .._files import path_arg
from .db import ResultsDB, remove_new, row
from .spec import Sweep, canonical

if TYPE_CHECKING:
    from .._progress import Bar, NoBar
    from ..controllers import Controller
    from ..experiments import Experiment
    from .spec import Scenario, Scenarios

#: a chunk's task: (scenario id, law, gains, variation), see Scenario.task
Task = tuple[str, str, dict[str, Any], dict[str, Any]]
#: what an engine yields: a chunk of scenarios and their metrics records
_Done = Generator[tuple[list["Scenario"], list[dict[str, Any]]], None, None]

__all__ = ["Job", "run_chunk", "run_sweep", "SweepRun", "ENGINES", "MAX_ATTEMPTS"]

Engine = Literal["local", "dask"]
ENGINES = ("local", "dask")

#: submissions of one chunk before the dask engine gives up on it
MAX_ATTEMPTS = 5


@dataclass(frozen=True, eq=False)
class Job:
    """What every chunk of a sweep shares: the nominal arm, the experiment and the
    :func:`planarm.simulate_batch` options.

    Examples
    --------
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> job = sw.Job.of(s)
    >>> job.experiment.name, job.simulation["method"], job.simulation["control_dt"]
    ('circle', 'rk4', 0.001)
    """

    arm: PlanarArm
    experiment: Experiment
    simulation: dict[str, Any]

    @classmethod
    def of(cls, sweep: Sweep) -> "Job":
        return cls(sweep.arm, sweep.experiment, dict(sweep.simulation))


def run_chunk(job: Job, tasks: Iterable[Task], parallel: bool = True) -> list[dict[str, Any]]:
    """Simulate a chunk: ``tasks`` are ``(id, law, gains, variation)`` tuples
    (:meth:`Scenario.task`); returns one metrics record per task, in order.

    Controllers are designed on the nominal arm (``model=arm``), the plants are
    ``Variation(**variation).plant(arm)``.

    Examples
    --------
    A scenario's record holds the metrics :func:`planarm.simulate` gives it on its own:

    >>> import planarm
    >>> from planarm.uncertainty import Variation
    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> sc = s.scenarios[6]                         # ctc with a 1 kg payload
    >>> rec = sw.run_chunk(sw.Job.of(s), [sc.task()])[0]
    >>> arm, exp = s.arm, s.experiment
    >>> res = planarm.simulate(arm, planarm.controllers.make(sc.law, arm, model=arm),
    ...                        exp.reference, exp.t_final, variation=Variation(**sc.variation),
    ...                        q0=exp.q0, qd0=exp.qd0, method="rk4", dt_out=0.01)
    >>> bool(rec["rms_task"] == res.metrics().rms_task)
    True
    """
    from .. import simulate_batch

    arm, exp, sim = job.arm, job.experiment, job.simulation
    built: dict[str, Controller] = {}
    ctrls: list[Controller] = []
    variations: list[Variation] = []
    for _, law, gains, var in tasks:
        key = canonical([law, gains])
        if key not in built:
            built[key] = ctl.make(law, arm, model=arm, **gains)
        ctrls.append(built[key])
        variations.append(Variation(**var))
    res = simulate_batch(arm, ctrls, exp.reference, exp.t_final, variations=variations,
                         environment=exp.environment,
                         q0=exp.q0, qd0=exp.qd0, method="rk4",
                         control_dt=sim["control_dt"], substeps=sim["substeps"],
                         dt_out=sim["dt_out"], torque_limit=sim["torque_limit"],
                         parallel=parallel)
    recs = res.records()
    ft = getattr(res, "fail_time", None)
    for b, r in enumerate(recs):
        t = None if ft is None else float(ft[b])
        r["fail_time"] = None if t is None or t != t else t
    return recs


@dataclass
class SweepRun:
    """What :func:`run_sweep` did.

    Examples
    --------
    A second run finds every scenario in the database and computes none:

    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s = sw.parse_sweep({"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                               "metrics": ["rms_task"]},
    ...                     "experiment": {"t_final": 0.5},
    ...                     "controllers": {"pd": {}, "ctc": {}},
    ...                     "parameters": {"payload": {"values": [0.0, 1.0]}}})
    >>> db = os.path.join(tempfile.mkdtemp(), "demo.sqlite")
    >>> run = sw.run_sweep(s, db)
    >>> run.total, run.computed, run.failed
    (8, 8, 0)
    >>> again = sw.run_sweep(s, db)
    >>> again.existing, again.computed
    (8, 0)
    """

    db: str
    engine: str
    total: int
    existing: int
    computed: int = 0
    failed: int = 0
    retried: int = 0
    elapsed: float = 0.0
    steps_per_scenario: int = 0
    workers: int | None = None
    chunks: int = 0
    events: list[str] = field(default_factory=list)

    @property
    def scenarios_per_second(self) -> float:
        return self.computed / self.elapsed if self.elapsed > 0 else 0.0

    @property
    def steps_per_second(self) -> float:
        return self.scenarios_per_second * self.steps_per_scenario

    def to_dict(self) -> dict[str, Any]:
        return {"db": self.db, "engine": self.engine, "total": self.total,
                "existing": self.existing, "computed": self.computed, "failed": self.failed,
                "retried": self.retried, "chunks": self.chunks, "elapsed": self.elapsed,
                "workers": self.workers, "scenarios_per_second": self.scenarios_per_second,
                "steps_per_second": self.steps_per_second}


def run_sweep(sweep: Sweep, db_path: str, *, engine: Engine = "local",
              scheduler: str | None = None, workers: int | None = None,
              batch_size: int | None = None, progress: bool = False,
              connect_timeout: float = 30.0) -> SweepRun:
    """Compute every scenario of ``sweep`` missing from the database ``db_path``.

    Parameters
    ----------
    sweep : Sweep
        From :func:`planarm.sweep.load_sweep`.
    db_path : str
        SQLite file; created when missing, resumed when it holds this sweep.
    engine : {"local", "dask"}
    scheduler : str, optional
        ``dask``: the address of a running scheduler (``tcp://host:8786``);
        default a LocalCluster on 127.0.0.1.
    workers : int, optional
        ``local``: compute threads (default all cores); ``dask``: LocalCluster
        worker processes (default the number of cores).
    batch_size : int, optional
        Scenarios per chunk (default ``sweep.batch_size``); never changes a result.
    progress : bool
        A tqdm bar on stderr (scenarios/s, steps/s, ETA).
    connect_timeout : float
        ``dask``: seconds to reach the scheduler [s].

    Returns
    -------
    SweepRun

    Examples
    --------
    Interrupted or grown (more ``samples``), a sweep resumes where its database
    stops:

    >>> import os, tempfile
    >>> import planarm.sweep as sw
    >>> s_table = {"sweep": {"name": "demo", "experiment": "circle", "samples": 2,
    ...                      "metrics": ["rms_task"]},
    ...            "experiment": {"t_final": 0.5},
    ...            "controllers": {"pd": {}, "ctc": {}},
    ...            "parameters": {"payload": {"values": [0.0, 1.0]}}}
    >>> s = sw.parse_sweep(s_table)
    >>> db = os.path.join(tempfile.mkdtemp(), "demo.sqlite")
    >>> run = sw.run_sweep(s, db)
    >>> run.total, run.computed, run.steps_per_scenario
    (8, 8, 500)
    >>> more = sw.parse_sweep(s_table, samples=3)         # as planarm sweep --samples 3
    >>> again = sw.run_sweep(more, db)
    >>> again.total, again.existing, again.computed
    (12, 8, 4)
    """
    if not isinstance(sweep, Sweep):
        raise ConfigError(f"run_sweep: sweep: expected a planarm.sweep.Sweep (from "
                          f"load_sweep or parse_sweep), got {type(sweep).__name__}")
    db_path = path_arg("run_sweep: db_path", db_path)
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ConfigError(f"engine: expected one of {', '.join(ENGINES)}, got {shown(engine)}")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ConfigError(f"scheduler: expected the address of a Dask scheduler (a str such "
                          f"as tcp://10.0.0.1:8786) or None, got {shown(scheduler)}")
    flag("progress", progress)
    connect_timeout = finite_scalar("connect_timeout", connect_timeout, positive=True)
    if scheduler is not None and engine != "dask":
        raise ConfigError("scheduler: only used with engine='dask'")
    if workers is not None:
        workers = integer("workers", workers, minimum=1, whole_floats=True)
    if scheduler is not None and workers is not None:
        raise ConfigError("workers: the workers of an existing scheduler are started with "
                          "`dask worker`; give workers only without a scheduler")
    batch = integer("batch_size", sweep.batch_size if batch_size is None else batch_size,
                    minimum=1, whole_floats=True)
    if engine == "local" and workers is not None:
        threads(workers)   # at most this machine's cores: checked before the file is made
    new = not os.path.lexists(db_path)
    try:
        return _run(sweep, db_path, engine, scheduler, workers, batch, progress,
                    connect_timeout)
    except Exception:
        # a database this call created and wrote no scenario to is not left behind
        # (a failure before the first chunk: a cluster not reached, a bad scenario)
        if new:
            remove_new(db_path)
        raise


def _run(sweep: Sweep, db_path: str, engine: str, scheduler: str | None,
         workers: int | None, batch: int, progress: bool, connect_timeout: float) -> SweepRun:
    """:func:`run_sweep` once its arguments are checked."""
    scenarios = sweep.scenarios
    with ResultsDB(db_path, sweep) as db:
        # what is there already, a block of ids at a time (nothing to look up in a new file)
        existing = 0 if db.count() == 0 else sum(
            len(db.existing(s.id for s in block)) for block in scenarios.chunks(_LOOKUP))
        todo = len(scenarios) - existing
        run = SweepRun(db=db.path, engine=engine, total=len(scenarios), existing=existing,
                       steps_per_scenario=sweep.steps_per_scenario(), workers=workers)
        if not todo:
            return run
        run.chunks = -(-todo // batch)
        job = Job.of(sweep)
        chunks = _missing(scenarios, db, batch, skip=existing > 0)
        source = (_local(job, chunks, workers) if engine == "local"
                  else _dask(job, chunks, scheduler, workers, run, connect_timeout))
        bar = _bar(todo, sweep.name, progress)
        t0 = time.perf_counter()
        try:
            for chunk, records in source:
                rows = [row(s, r, sweep.sha256) for s, r in zip(chunk, records)]
                db.insert(rows)
                run.computed += len(rows)
                run.failed += sum(1 for r in rows if r["status"] != 0)
                run.elapsed = time.perf_counter() - t0
                bar.update(len(rows))
                bar.set_postfix_str(f"{run.steps_per_second:.3g} steps/s", refresh=False)
        finally:
            run.elapsed = time.perf_counter() - t0
            source.close()
            bar.close()
    return run


#: scenarios whose ids are looked up in the database at a time
_LOOKUP = 1024


def _missing(scenarios: Scenarios, db: ResultsDB, batch: int,
             skip: bool) -> Iterator[list[Scenario]]:
    """The scenarios not in ``db``, in order, as chunks of ``batch`` (the last one
    shorter): built as they are needed, so memory follows ``batch``, not the sweep."""
    chunk: list[Scenario] = []
    for block in scenarios.chunks(max(batch, _LOOKUP) if skip else batch):
        done = db.existing(s.id for s in block) if skip else ()
        for s in block:
            if s.id not in done:
                chunk.append(s)
                if len(chunk) == batch:
                    yield chunk
                    chunk = []
    if chunk:
        yield chunk


def _bar(total: int, desc: str, progress: bool) -> Bar | NoBar:
    return progress_bar(total, desc, enabled=progress, unit="scenario", smoothing=0.05,
                        dynamic_ncols=True)


# -- engines --------------------------------------------------------------------------------
def threads(workers: object) -> int:
    """``workers`` as a number of numba threads for this machine: an integer from 1 to
    ``NUMBA_NUM_THREADS`` (the cores), or a ConfigError."""
    import numba

    from .. import _validate as v

    n = v.integer("workers", workers, minimum=1)
    top = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    if n > top:
        raise ConfigError(f"workers: expected at most {top} threads on this machine "
                          f"(NUMBA_NUM_THREADS), got {n}")
    return n


def _local(job: Job, chunks: Iterable[list[Scenario]], workers: int | None) -> _Done:
    """``(chunk, records)`` per chunk of scenarios, computed here one after another."""
    import numba

    old = numba.get_num_threads()
    if workers is not None:
        numba.set_num_threads(threads(workers))
    try:
        for chunk in chunks:
            yield chunk, run_chunk(job, [s.task() for s in chunk], True)
    finally:
        numba.set_num_threads(old)


def _planarm_version() -> str:
    import planarm

    return planarm.__version__


def _dask(job: Job, chunks: Iterable[list[Scenario]], scheduler: str | None,
          workers: int | None, run: SweepRun, connect_timeout: float = 30.0) -> _Done:
    """``(chunk, records)`` per chunk of scenarios, as the cluster completes them;
    about two chunks per worker thread in flight, the next ones built as those
    complete."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - depends on the environment
        raise ConfigError("engine='dask': needs Dask distributed; install the 'sweep' "
                          "extra: pip install 'planarm[sweep]'") from None
    cluster = None
    client = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout=f"{connect_timeout}s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"scheduler: cannot reach a Dask scheduler at "
                                  f"{scheduler}: {exc}") from None
            except (ValueError, TypeError) as exc:   # not an address Dask can parse
                raise ConfigError(f"scheduler: expected the address of a Dask scheduler "
                                  f"such as tcp://10.0.0.1:8786, got {scheduler!r} "
                                  f"({exc})") from None
        else:
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1,
                                   threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster)
        try:
            client.wait_for_workers(1, timeout=120)
        except TimeoutError:
            raise ConfigError(f"scheduler: no Dask worker joined {scheduler} within 120 s; "
                              f"start some with `dask worker {scheduler}`") from None
        from .. import __version__

        versions = {v for v in client.run(_planarm_version).values()}
        if versions - {__version__}:
            raise ConfigError(f"scheduler: the Dask workers run planarm "
                              f"{', '.join(sorted(versions))}, this client {__version__}; "
                              f"install the same version everywhere")
        info = client.scheduler_info()["workers"]
        slots = sum(w.get("nthreads", 1) for w in info.values()) or 1
        run.workers = run.workers or len(info)
        inflight = max(4, 2 * slots + 1)
        ac = as_completed()
        which: dict[Any, int] = {}
        attempts: dict[int, int] = {}
        # chunk index -> its scenarios, until written
        inflight_chunks: dict[int, list[Scenario]] = {}
        source = enumerate(chunks)

        def submit(i: int) -> None:
            tasks = [s.task() for s in inflight_chunks[i]]
            f = client.submit(run_chunk, job, tasks, False, pure=False, retries=0)
            which[f.key] = i
            attempts[i] = attempts.get(i, 0) + 1
            ac.add(f)

        def submit_next() -> None:
            for i, chunk in source:
                inflight_chunks[i] = chunk
                submit(i)
                return

        for _ in range(inflight):
            submit_next()
        for fut in ac:
            i = which.pop(fut.key)
            try:
                records = fut.result()
            except PlanarmError:
                raise
            except Exception as exc:  # KilledWorker, CommClosedError, a crashed process
                if attempts[i] >= MAX_ATTEMPTS:
                    raise SimulationError(f"dask: chunk {i} ({len(inflight_chunks[i])} "
                                          f"scenarios) failed {attempts[i]} times; last "
                                          f"error: {type(exc).__name__}: {exc}") from None
                run.retried += 1
                run.events.append(f"chunk {i}: {type(exc).__name__}, submitted again")
                submit(i)
                continue
            finally:
                fut.release()
            yield inflight_chunks.pop(i), records
            attempts.pop(i, None)
            submit_next()
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

