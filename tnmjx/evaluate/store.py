"""The evaluation store: one SQLite file (WAL mode) of inputs, outcomes and timings.

Schema (format ``tnmjx-evaluations``, version :data:`SCHEMA_VERSION`):

- ``meta(name, value)``: the format and schema version;
- ``settings(settings_key, settings)``: each distinct simulator/fidelity/model
  setting, as canonical JSON (:mod:`tnmjx.evaluate.keys`);
- ``batches(batch_id, shape, n_sub, size, wall_time, worker, committed_at)``:
  one row per simulated batch;
- ``evaluations``: one row per evaluation, keyed by the canonical hash
  ``key``: the inputs (design and scenario JSON, combination and its parts,
  the 17 continuous variables by name), the outcomes of
  :data:`OUTCOME_COLUMNS`, and timings (the design's share of its batch's
  wall time, the batch id, the commit time).

Every batch is written in one transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``):
a crash leaves whole batches or nothing.  ``synchronous = NORMAL`` (the
default) makes a committed batch survive the writing process being killed,
and the file consistent after a power loss, which may lose the last commits
(``synchronous="FULL"`` keeps those too, at one fsync per batch).  After
every batch the write-ahead log is copied into the main file (a passive WAL
checkpoint), so the ``.db`` file on its own holds every committed batch even
when its ``-wal`` side file is lost: a copy of the file alone, taken between
batches, or a machine taken away before the run closed the store (SQLite's
automatic checkpoint waits for 1,000 pages, hundreds of missions).  Only one
process (the coordinator) writes; readers may open the file at any time.
SQLite stores NaN as NULL; reads turn NULL back into NaN.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

import numpy as np

from tnmjx.design import catalogue, variables
from tnmjx.errors import DesignError, TnmjxError
from tnmjx.evaluate.objective import ObjectiveConfig, objective, violation
from tnmjx.fileio import write_atomic, write_csv_atomic

FORMAT = "tnmjx-evaluations"
SCHEMA_VERSION = 1
MEMORY = ":memory:"

#: (name, SQL type) of the stored outcome of one evaluation, in order.
OUTCOME_COLUMNS: tuple[tuple[str, str], ...] = (
    ("fuel", "REAL"), ("cqi", "REAL"), ("n_locked", "INTEGER"), ("success", "INTEGER"), ("failure", "TEXT"),
    ("failure_time", "REAL"), ("failed_thread", "INTEGER"), ("peak_net", "REAL"), ("peak_corner", "REAL"),
    ("peak_closing", "REAL"), ("peak_tether", "REAL"), ("V_n", "REAL"), ("S_n", "REAL"), ("q_n", "REAL"),
    ("inside", "INTEGER"), ("first_contact", "REAL"), ("locked_mask", "INTEGER"), ("timestep", "REAL"),
    ("dt_bound", "REAL"),
)
#: (name, SQL type) of the inputs stored with each evaluation.
INPUT_COLUMNS: tuple[tuple[str, str], ...] = (
    ("settings_key", "TEXT"), ("design", "TEXT"), ("scenario", "TEXT"), ("combination", "INTEGER"),
    ("thruster", "INTEGER"), ("material", "INTEGER"), ("N_k", "INTEGER"), ("K_cls", "INTEGER"),
    *((name, "REAL") for name in variables.NAMES),
)
TIMING_COLUMNS: tuple[tuple[str, str], ...] = (("wall_time", "REAL"), ("batch_id", "INTEGER"), ("created_at", "REAL"))
OUTCOME_NAMES = tuple(n for n, _ in OUTCOME_COLUMNS)
_REAL = {n for n, t in (*OUTCOME_COLUMNS, *INPUT_COLUMNS, *TIMING_COLUMNS) if t == "REAL"}
_BOOL = {"success", "inside"}
_ALL = ("key", *(n for n, _ in INPUT_COLUMNS), *OUTCOME_NAMES, *(n for n, _ in TIMING_COLUMNS))
_ALLOWED_PATH = "a SQLite file path whose folder exists and is writable, or ':memory:'"
_CHUNK = 900  # bound parameters per IN (...) query, well under SQLite's limit


def outcome_records(outcomes) -> list[dict]:
    """The stored outcome columns of each rollout of an :class:`~tnmjx.sim.Outcomes`, (B,) dicts.

    ``locked_mask`` packs the (12,) locked flags as bits (segment j -> bit j).
    """
    from tnmjx.sim.mission import THREAD_CLASS_CODES

    records = []
    locked = np.asarray(outcomes.locked, dtype=bool)
    bits = 1 << np.arange(locked.shape[1], dtype=np.int64)
    for i in range(len(outcomes.fuel)):
        rec = {
            "fuel": float(outcomes.fuel[i]), "cqi": float(outcomes.cqi[i]), "n_locked": int(outcomes.n_locked[i]),
            "success": bool(outcomes.success[i]), "failure": str(outcomes.failure[i]),
            "failure_time": float(outcomes.failure_time[i]), "failed_thread": int(outcomes.failed_thread[i]),
            **{f"peak_{c}": float(outcomes.peak_tension[i, k]) for c, k in THREAD_CLASS_CODES.items()},
            "V_n": float(outcomes.V_n[i]), "S_n": float(outcomes.S_n[i]), "q_n": float(outcomes.q_n[i]),
            "inside": bool(outcomes.inside[i]), "first_contact": float(outcomes.first_contact[i]),
            "locked_mask": int(np.sum(bits[locked[i]])), "timestep": float(outcomes.timestep),
            "dt_bound": float(outcomes.dt_bound[i]),
        }
        records.append(rec)
    return records


def _fix(name: str, value):
    if value is None and name in _REAL:
        return float("nan")
    if name in _BOOL:
        return bool(value)
    return value


class Store:
    """An evaluation store in one SQLite file.

    Args:
        path: file path (created with its tables when missing), or ``":memory:"``.
        readonly: open an existing store for reading only.
        synchronous: SQLite's ``synchronous`` setting, ``"NORMAL"`` or ``"FULL"`` (see the module doc).

    Raises:
        DesignError: field ``store``, when the path cannot be opened or holds
            something other than a tnmjx store.
    """

    def __init__(self, path: str | Path = MEMORY, *, readonly: bool = False, synchronous: str = "NORMAL"):
        if synchronous not in ("NORMAL", "FULL"):
            raise DesignError("synchronous", f"unknown setting {synchronous!r}", "'NORMAL' or 'FULL'")
        self.path = str(path)
        self.readonly = readonly
        self.synchronous = synchronous
        self._conn = self._open()

    # -- opening ---------------------------------------------------------------
    def _open(self) -> sqlite3.Connection:
        if self.path != MEMORY:
            p = Path(self.path)
            if p.is_dir():
                raise DesignError("store", f"{self.path!r} is a folder, not a file", _ALLOWED_PATH)
            if not p.parent.is_dir():
                raise DesignError("store", f"folder {str(p.parent)!r} of {self.path!r} does not exist", _ALLOWED_PATH)
            if self.readonly and not p.is_file():
                raise DesignError("store", f"{self.path!r} does not exist", "an existing store file")
        try:
            if self.readonly:
                conn = sqlite3.connect(f"file:{Path(self.path).resolve()}?mode=ro", uri=True, isolation_level=None)
            else:
                conn = sqlite3.connect(self.path, isolation_level=None)
            conn.execute("PRAGMA busy_timeout = 10000")
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not self.readonly and self.path != MEMORY:
                conn.execute("PRAGMA journal_mode = WAL")
                conn.execute(f"PRAGMA synchronous = {self.synchronous}")
        except sqlite3.Error as exc:
            raise DesignError("store", f"cannot open {self.path!r} as a SQLite store: {exc}", _ALLOWED_PATH) from None
        try:
            if tables:
                self._check(conn, tables)
            elif self.readonly:
                raise DesignError("store", f"{self.path!r} holds no tnmjx store", "a store written by tnmjx")
            else:
                self._create(conn)
        except sqlite3.Error as exc:
            conn.close()
            raise DesignError("store", f"cannot use {self.path!r}: {exc}", _ALLOWED_PATH) from None
        except DesignError:
            conn.close()
            raise
        return conn

    def _check(self, conn, tables) -> None:
        if "meta" not in tables:
            raise DesignError("store", f"{self.path!r} is a SQLite file but not a tnmjx store",
                              "a store written by tnmjx")
        meta = dict(conn.execute("SELECT name, value FROM meta"))
        if meta.get("format") != FORMAT or meta.get("schema_version") != str(SCHEMA_VERSION):
            raise DesignError("store", f"{self.path!r} has format {meta.get('format')!r} version "
                              f"{meta.get('schema_version')!r}", f"{FORMAT} version {SCHEMA_VERSION}")

    def _create(self, conn) -> None:
        cols = ", ".join(f'"{n}" {t}' for n, t in (*INPUT_COLUMNS, *OUTCOME_COLUMNS, *TIMING_COLUMNS))
        conn.execute("BEGIN IMMEDIATE")
        conn.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT)")
        conn.executemany("INSERT INTO meta VALUES (?, ?)",
                         [("format", FORMAT), ("schema_version", str(SCHEMA_VERSION))])
        conn.execute("CREATE TABLE settings (settings_key TEXT PRIMARY KEY, settings TEXT NOT NULL)")
        conn.execute("CREATE TABLE batches (batch_id INTEGER PRIMARY KEY AUTOINCREMENT, shape TEXT, n_sub INTEGER, "
                     "size INTEGER, wall_time REAL, worker TEXT, committed_at REAL)")
        conn.execute(f"CREATE TABLE evaluations (key TEXT PRIMARY KEY, {cols})")
        conn.execute("COMMIT")

    # -- context ---------------------------------------------------------------
    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def conn(self) -> sqlite3.Connection:
        if self._conn is None:
            raise TnmjxError(f"store {self.path!r} is closed")
        return self._conn

    # -- writing ---------------------------------------------------------------
    def put_batch(self, rows: list[dict], *, settings_key: str, settings: str, shape: str = "", n_sub: int = 0,
                  wall_time: float = float("nan"), worker: str = "") -> int:
        """Write one simulated batch in one transaction; returns its batch id.

        Args:
            rows: per evaluation a dict with ``key``, the input columns
                (:data:`INPUT_COLUMNS` but ``settings_key``) and the outcome
                columns (:data:`OUTCOME_COLUMNS`) and ``wall_time``.
            settings_key, settings: digest and canonical JSON of the settings.
            shape, n_sub, wall_time, worker: the batch's shape name, physics
                steps per control period, wall seconds and worker address.

        A key already stored is left as it is (its first outcome wins).
        """
        if self.readonly:
            raise TnmjxError(f"store {self.path!r} is open read-only")
        conn = self.conn
        names = [n for n in _ALL if n not in ("batch_id", "created_at")]
        sql = (f"INSERT OR IGNORE INTO evaluations ({', '.join(_q(n) for n in names)}, batch_id, created_at) "
               f"VALUES ({', '.join('?' * len(names))}, ?, ?)")
        now = time.time()
        conn.execute("BEGIN IMMEDIATE")
        try:
            conn.execute("INSERT OR IGNORE INTO settings VALUES (?, ?)", (settings_key, settings))
            cur = conn.execute("INSERT INTO batches (shape, n_sub, size, wall_time, worker, committed_at) "
                               "VALUES (?, ?, ?, ?, ?, ?)", (shape, int(n_sub), len(rows), wall_time, worker, now))
            batch_id = cur.lastrowid
            values = []
            for r in rows:
                r = {**r, "settings_key": settings_key}
                values.append([_sql(r[n]) for n in names] + [batch_id, now])
            conn.executemany(sql, values)
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        if self.path != MEMORY:
            # PASSIVE: copies what no reader still needs and never waits for one (module doc)
            conn.execute("PRAGMA wal_checkpoint(PASSIVE)")
        return batch_id

    # -- reading ---------------------------------------------------------------
    def get(self, keys, columns=(*OUTCOME_NAMES, "wall_time")) -> dict[str, dict]:
        """Stored rows of the given keys: {key: {column: value}} (keys not stored are absent)."""
        keys = list(keys)
        cols = ", ".join(_q(c) for c in columns)
        found = {}
        for s in range(0, len(keys), _CHUNK):
            part = keys[s : s + _CHUNK]
            q = f"SELECT key, {cols} FROM evaluations WHERE key IN ({', '.join('?' * len(part))})"
            for row in self.conn.execute(q, part):
                found[row[0]] = {c: _fix(c, v) for c, v in zip(columns, row[1:], strict=True)}
        return found

    def __len__(self) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0])

    def __contains__(self, key: str) -> bool:
        return self.conn.execute("SELECT 1 FROM evaluations WHERE key = ?", (key,)).fetchone() is not None

    def rows(self, columns=_ALL) -> list[dict]:
        """Every evaluation, in the order they were committed, as dicts of ``columns``."""
        cols = ", ".join(_q(c) for c in columns)
        return [{c: _fix(c, v) for c, v in zip(columns, r, strict=True)}
                for r in self.conn.execute(f"SELECT {cols} FROM evaluations ORDER BY rowid")]

    def batches(self) -> list[dict]:
        names = ("batch_id", "shape", "n_sub", "size", "wall_time", "worker", "committed_at")
        return [dict(zip(names, r, strict=True))
                for r in self.conn.execute(f"SELECT {', '.join(names)} FROM batches ORDER BY batch_id")]

    def fuel_and_success(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) fuel (kg) and (N,) success of every stored evaluation."""
        rows = self.conn.execute("SELECT fuel, success FROM evaluations").fetchall()
        fuel = np.array([np.nan if f is None else f for f, _ in rows], dtype=float)
        return fuel, np.array([bool(s) for _, s in rows], dtype=bool)

    def integrity_check(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` ("ok" when sound)."""
        return str(self.conn.execute("PRAGMA integrity_check").fetchone()[0])

    # -- export ----------------------------------------------------------------
    def table(self, objective_config: ObjectiveConfig | None = None) -> dict[str, list]:
        """Every evaluation as columns, with ``objective`` and ``violation`` added (``design``, ``scenario`` JSON)."""
        rows = self.rows()
        cols = {c: [r[c] for r in rows] for c in _ALL}
        cols["objective"] = objective(cols["fuel"], cols["cqi"], cols["n_locked"], cols["success"],
                                      objective_config).tolist() if rows else []
        cols["violation"] = violation(cols["cqi"], cols["n_locked"], objective_config).tolist() if rows else []
        return cols

    def export(self, out: str | Path, fmt: str = "parquet", objective_config: ObjectiveConfig | None = None) -> int:
        """Write every evaluation to ``out`` as Parquet or CSV; returns the number of rows."""
        if fmt not in ("parquet", "csv"):
            raise DesignError("format", f"unknown export format {fmt!r}", "'parquet' or 'csv'")
        out = Path(out)
        if not out.parent.is_dir():
            raise DesignError("out", f"folder {str(out.parent)!r} does not exist", "a path in an existing folder")
        cols = self.table(objective_config)
        n = len(cols["key"])
        if fmt == "csv":
            write_csv_atomic(out, [list(cols), *([_csv(cols[c][i]) for c in cols] for i in range(n))])
            return n
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise TnmjxError("Parquet export needs pyarrow (pip install 'tnmjx[dist]')") from None
        types = {n: t for n, t in (*INPUT_COLUMNS, *OUTCOME_COLUMNS, *TIMING_COLUMNS)}
        arrays = {}
        for c, values in cols.items():
            t = "BOOL" if c in _BOOL else types.get(c, "REAL" if c in ("objective", "violation") else "TEXT")
            pa_type = {"REAL": pa.float64(), "INTEGER": pa.int64(), "TEXT": pa.string(), "BOOL": pa.bool_()}[t]
            arrays[c] = pa.array(values, type=pa_type)
        buf = pa.BufferOutputStream()
        pq.write_table(pa.table(arrays), buf)
        write_atomic(out, buf.getvalue().to_pybytes())
        return n


def _q(name: str) -> str:
    """A quoted SQL identifier."""
    return '"' + name.replace('"', '""') + '"'


def _sql(value):
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def _csv(value):
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bool):
        return int(value)
    return value


def input_columns(design, design_text: str, scenario_text: str) -> dict:
    """The input columns of one evaluation (all of :data:`INPUT_COLUMNS` but ``settings_key``)."""
    c = catalogue.combination(design.combination)
    return {
        "design": design_text, "scenario": scenario_text, "combination": design.combination,
        "thruster": c.thruster.number, "material": c.material.number, "N_k": c.shape.n_k, "K_cls": c.shape.k_cls,
        **dict(zip(variables.NAMES, design.x, strict=True)),
    }


def settings_of(store: Store, settings_key: str) -> dict:
    """The settings JSON stored under ``settings_key``, parsed."""
    row = store.conn.execute("SELECT settings FROM settings WHERE settings_key = ?", (settings_key,)).fetchone()
    if row is None:
        raise DesignError("settings_key", f"{settings_key!r} is not in {store.path!r}")
    return json.loads(row[0])
