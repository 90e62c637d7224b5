"""Evaluation jobs and their persistent store (SQLite in the service's folder).

A job is what `colmar evaluate` takes (methods, scenes, N, T, seeds, the env config)
plus whether to fit 3DGS to one episode per method. Its id is given by the submitter
(the trainer uses `train-<run id>-iter<N>`) or derived from the spec's content, so
submitting the same job twice is one job.

States: queued -> running -> done | failed. A service that starts finds jobs left
`running` by a predecessor that died and queues them again; `attempts` counts runs.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterator

from colmar import jsonout
from colmar.baselines import is_learned
from colmar.errors import ColmarError


@dataclass(frozen=True)
class JobSpec:
    methods: list[str]
    scenes: str
    agents: list[int]
    budgets: list[int]
    seeds: list[int]
    env: dict = field(default_factory=dict)  # a full EnvConfig as a plain dict
    reconstruct: list[str] = field(default_factory=list)  # methods whose first episode gets a 3DGS fit
    splat_iterations: int = 300
    workers: int = 0  # > 0: the job's episodes run as Ray tasks on that many CPUs
    origin: dict = field(default_factory=dict)  # e.g. {"run_dir": ..., "iteration": 8} for trainer jobs

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "JobSpec":
        return cls(**json.loads(text))

    def content_id(self) -> str:
        return "job-" + hashlib.sha256(self.to_json().encode()).hexdigest()[:12]


def check_job_id(job_id: str) -> str:
    if not job_id or not all(c.isalnum() or c in "-_." for c in job_id) or job_id.startswith("."):
        raise ColmarError(f"job id {job_id!r}: use letters, digits, '-', '_' and '.' only")
    return job_id


class JobStore:
    """One SQLite file; every call opens its own connection, so threads and restarts share it safely."""

    def __init__(self, path: str | Path, read_only: bool = False):
        """`read_only`: read a store that exists (a stopped service's), never create or change it."""
        self.path, self.read_only = Path(path), read_only
        if read_only:
            if not self.path.is_file():
                raise ColmarError(f"{self.path}: no job store here (`colmar service start --dir DIR` makes "
                                  f"DIR/jobs.sqlite)")
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._connect() as db:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("""CREATE TABLE IF NOT EXISTS jobs (
                seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT UNIQUE NOT NULL, spec TEXT NOT NULL,
                state TEXT NOT NULL, attempts INTEGER NOT NULL DEFAULT 0, submitted REAL NOT NULL,
                started REAL, finished REAL, result TEXT, error TEXT)""")

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        target, uri = (f"file:{self.path.resolve()}?mode=ro", True) if self.read_only else (self.path, False)
        try:
            db = sqlite3.connect(target, timeout=30.0, isolation_level=None, uri=uri)  # autocommit; BEGIN where needed
        except sqlite3.Error as error:
            raise ColmarError(f"{self.path}: cannot open the job store ({error})") from error
        db.row_factory = sqlite3.Row
        try:
            yield db
        except sqlite3.DatabaseError as error:
            raise ColmarError(f"{self.path}: job store unreadable ({error})") from error
        finally:
            db.close()

    def add(self, job_id: str, spec: JobSpec) -> bool:
        """Queue a job; False when `job_id` exists already (with the same spec: nothing to do)."""
        with self._connect() as db:
            row = db.execute("SELECT spec FROM jobs WHERE id = ?", (job_id,)).fetchone()
            if row is not None:
                if row["spec"] != spec.to_json():
                    raise ColmarError(f"job {job_id} exists with a different spec; pick another --id")
                return False
            db.execute("INSERT INTO jobs (id, spec, state, submitted) VALUES (?, ?, 'queued', ?)",
                       (job_id, spec.to_json(), time.time()))
            return True

    def requeue_interrupted(self) -> list[str]:
        """Jobs left `running` by a service that died: queue them again (a new service calls this once)."""
        with self._connect() as db:
            ids = [r["id"] for r in db.execute("SELECT id FROM jobs WHERE state = 'running' ORDER BY seq")]
            db.execute("UPDATE jobs SET state = 'queued' WHERE state = 'running'")
        return ids

    def claim_next(self) -> tuple[str, JobSpec] | None:
        """The oldest queued job, marked running (one service per store claims)."""
        with self._connect() as db:
            db.execute("BEGIN IMMEDIATE")
            row = db.execute("SELECT id, spec FROM jobs WHERE state = 'queued' ORDER BY seq LIMIT 1").fetchone()
            if row is None:
                db.execute("COMMIT")
                return None
            db.execute("UPDATE jobs SET state = 'running', attempts = attempts + 1, started = ?, error = NULL "
                       "WHERE id = ?", (time.time(), row["id"]))
            db.execute("COMMIT")
        return row["id"], JobSpec.from_json(row["spec"])

    def finish(self, job_id: str, result: dict | None = None, error: str | None = None) -> None:
        state = "failed" if error is not None else "done"
        with self._connect() as db:
            db.execute("UPDATE jobs SET state = ?, finished = ?, result = ?, error = ? WHERE id = ?",
                       (state, time.time(), None if result is None else jsonout.dumps(result), error, job_id))

    def get(self, job_id: str) -> dict:
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        if row is None:
            raise ColmarError(f"no job {job_id!r} in {self.path}")
        return _plain(row)

    def list(self) -> list[dict]:
        with self._connect() as db:
            return [_plain(row) for row in db.execute("SELECT * FROM jobs ORDER BY seq")]


def _plain(row: sqlite3.Row) -> dict:
    job = {key: row[key] for key in row.keys() if key != "seq"}
    job["spec"] = json.loads(job["spec"])
    job["result"] = None if job["result"] is None else json.loads(job["result"])
    return job


RECONSTRUCT_CHOICES = ("none", "all", "checkpoints")
PROCEDURAL_KINDS = ("procedural", "procedural-train", "procedural-eval")


def absolute_scene_spec(specs: str) -> str:
    """The spec with mesh paths made absolute: the service resolves them in another process and folder."""
    parts = []
    for spec in (s.strip() for s in specs.split(",") if s.strip()):
        path, sep, options = spec.partition(":")
        parts.append(spec if path in PROCEDURAL_KINDS else str(Path(path).resolve()) + sep + options)
    return ",".join(parts)


def absolute_method(method: str) -> str:
    if not method.startswith("ckpt:"):
        return method
    from colmar.baselines.learned import parse_checkpoint_method

    path, label = parse_checkpoint_method(method)
    return f"ckpt:{Path(path).resolve()}@{label}"


def make_spec(methods, scenes: str, agents, budgets, seeds, env: dict, reconstruct: str = "none",
              splat_iterations: int = 300, workers: int = 0, origin: dict | None = None) -> JobSpec:
    """A checked job spec from `colmar evaluate`-style arguments; errors name the bad value.

    `reconstruct`: which methods get a 3DGS fit of their first episode: none, all, or checkpoints
    (the learned policies, `ckpt:` methods and the shipped `colmar`: what a training run wants to follow)."""
    from colmar.eval.plan import parse_agents, parse_budgets, parse_methods, parse_scenes, parse_seeds

    # Labels are taken before paths become absolute, so `ckpt:runs/x.pt` keeps its short name.
    methods = [absolute_method(m) for m in parse_methods(methods)]
    parse_scenes(scenes)
    if reconstruct not in RECONSTRUCT_CHOICES:
        raise ColmarError(f"reconstruct={reconstruct!r}: expected one of {', '.join(RECONSTRUCT_CHOICES)}")
    fitted = [m for m in methods if reconstruct == "all" or (reconstruct == "checkpoints" and is_learned(m))]
    if splat_iterations < 1:
        raise ColmarError(f"--splat-iterations must be >= 1, got {splat_iterations}")
    if workers < 0:
        raise ColmarError(f"--workers must be >= 0, got {workers}")
    return JobSpec(methods=methods, scenes=absolute_scene_spec(scenes), agents=parse_agents(agents),
                   budgets=parse_budgets(budgets), seeds=parse_seeds(seeds), env=env,
                   reconstruct=fitted, splat_iterations=splat_iterations, workers=workers,
                   origin=origin or {})
