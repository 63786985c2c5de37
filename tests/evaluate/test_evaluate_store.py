"""The store: canonical keys, round trips with NaN, one transaction per batch, export, bad paths."""

import dataclasses
import sqlite3
import time

import numpy as np
import pytest
from _evaluate_helpers import SHORT, aiming_variants, fake_outcomes

from tnmjx.design import Scenario, baseline, reference_scenario
from tnmjx.errors import DesignError
from tnmjx.evaluate import OUTCOME_NAMES, Store, key_of
from tnmjx.evaluate.store import input_columns, outcome_records
from tnmjx.sim import REFERENCE, Fidelity


def _rows(designs, start=0):
    out = fake_outcomes(designs)
    return [{"key": f"k{start + i}", **input_columns(d, "{}", "{}"), **r, "wall_time": 0.5}
            for i, (d, r) in enumerate(zip(designs, outcome_records(out), strict=True))]


def test_key_is_canonical_and_covers_every_setting():
    d, sc = baseline(), reference_scenario()
    k = key_of(d, sc, SHORT)
    assert k == key_of(baseline(), Scenario(), SHORT)
    assert k == key_of(d.replace(dx_1=-0.0), sc, SHORT), "-0.0 and 0.0 are one design"
    assert len(k) == 64 and int(k, 16) >= 0
    assert k == key_of(d, sc, dataclasses.replace(SHORT, nthread=2)), "threads cannot change an outcome"
    others = [
        key_of(d.replace(dx_1=1e-12), sc, SHORT),
        key_of(d.replace(combination=d.combination + 1), sc, SHORT),
        key_of(d, Scenario(omega_deg=(10.0, 30.0, 11.0)), SHORT),
        key_of(d, sc, dataclasses.replace(SHORT, fidelity=REFERENCE)),
        key_of(d, sc, dataclasses.replace(SHORT, fidelity=Fidelity(name="production", stiffness_scale=0.1,
                                                                   dt_safety=0.8))),
        key_of(d, sc, dataclasses.replace(SHORT, mission=SHORT.mission.shortened(0.2))),
        key_of(d, sc, dataclasses.replace(SHORT, model=SHORT.model.replace(friction=0.2))),
    ]
    assert len({k, *others}) == len(others) + 1


def test_round_trip_nan_and_types(tmp_path):
    designs = aiming_variants(3)
    with Store(tmp_path / "s.db") as st:
        t0 = time.time()
        bid = st.put_batch(_rows(designs), settings_key="s", settings="{}", shape="nk11_kcls+1", n_sub=75,
                           wall_time=1.5, worker="here")
        t1 = time.time()
        got = st.get(["k0", "k2", "missing"])
    assert set(got) == {"k0", "k2"}
    rec = outcome_records(fake_outcomes(designs))[2]
    for name in OUTCOME_NAMES:
        a, b = got["k2"][name], rec[name]
        assert (np.isnan(a) and np.isnan(b)) if isinstance(b, float) and np.isnan(b) else a == b, name
        assert type(a) is type(b), name
    assert got["k0"]["locked_mask"] == 4095 and got["k0"]["success"] is True
    with Store(tmp_path / "s.db", readonly=True) as st:
        assert len(st) == 3 and "k1" in st
        (batch,) = st.batches()
        assert t0 <= batch.pop("committed_at") <= t1  # the commit's clock time, s since the epoch
        assert batch == {"batch_id": bid, "shape": "nk11_kcls+1", "n_sub": 75, "size": 3, "wall_time": 1.5,
                         "worker": "here"}
        assert st.integrity_check() == "ok"
    conn = sqlite3.connect(tmp_path / "s.db")
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_a_failing_batch_writes_nothing(tmp_path):
    with Store(tmp_path / "s.db") as st:
        rows = _rows(aiming_variants(3))
        del rows[2]["fuel"]
        with pytest.raises(KeyError, match="fuel"):
            st.put_batch(rows, settings_key="s", settings="{}")
        assert len(st) == 0 and st.batches() == []
        st.put_batch(_rows(aiming_variants(2)), settings_key="s", settings="{}")
        st.put_batch(_rows(aiming_variants(2)), settings_key="s", settings="{}")  # same keys: kept once
        assert len(st) == 2


def test_the_db_file_alone_holds_every_committed_batch_while_the_store_is_open(tmp_path):
    """The side files (-wal, -shm) are lost when a machine is taken away or only the .db file is copied:
    a batch must be in the main file as soon as put_batch returns, not at SQLite's 1,000-page checkpoint."""
    import shutil

    with Store(tmp_path / "s.db") as st:
        st.put_batch(_rows(aiming_variants(2)), settings_key="s", settings="{}")
        st.put_batch(_rows(aiming_variants(3), start=2), settings_key="s", settings="{}")
        assert (tmp_path / "s.db-wal").is_file(), "the store is open in WAL mode"
        (tmp_path / "copy").mkdir()
        shutil.copy(tmp_path / "s.db", tmp_path / "copy" / "s.db")  # the main file only
    with Store(tmp_path / "copy" / "s.db", readonly=True) as cp:
        assert len(cp) == 5 and len(cp.batches()) == 2 and cp.integrity_check() == "ok"


def test_export_parquet_and_csv(tmp_path):
    import csv

    import pyarrow.parquet as pq
    with Store(tmp_path / "s.db") as st:
        st.put_batch(_rows(aiming_variants(4)), settings_key="s", settings="{}")
        assert st.export(tmp_path / "out.parquet", "parquet") == 4
        assert st.export(tmp_path / "out.csv", "csv") == 4
        with pytest.raises(DesignError, match="format"):
            st.export(tmp_path / "out.x", "xlsx")
    table = pq.read_table(tmp_path / "out.parquet")
    assert table.num_rows == 4
    assert {"key", "combination", "L_net", "fuel", "cqi", "n_locked", "success", "failure", "objective",
            "violation", "wall_time"} <= set(table.column_names)
    assert table.column("success").type == "bool"
    assert np.isnan(table.column("failure_time").to_numpy()).all()
    with open(tmp_path / "out.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and float(rows[0]["L_net"]) == 22.0
    assert float(rows[0]["objective"]) == float(rows[0]["fuel"])  # fake outcomes succeed


def test_export_is_atomic(tmp_path, crash_keeps_old):
    """An export that fails part way (here its final rename) leaves the previous export whole."""
    import pyarrow.parquet as pq
    with Store(tmp_path / "s.db") as st:
        st.put_batch(_rows(aiming_variants(3)), settings_key="s", settings="{}")
        out = tmp_path / "exports"
        crash_keeps_old(out / "s.csv", lambda: st.export(out / "s.csv", "csv"))
        crash_keeps_old(out / "s.parquet", lambda: st.export(out / "s.parquet", "parquet"))
    assert (out / "s.csv").read_text().count("\n") == 4
    assert pq.read_table(out / "s.parquet").num_rows == 3


@pytest.mark.parametrize("kind", ["folder", "no_parent", "not_sqlite", "foreign_sqlite", "readonly_missing"])
def test_unreadable_store_paths_are_rejected(tmp_path, kind):
    path = {"folder": tmp_path, "no_parent": tmp_path / "nope" / "s.db"}.get(kind, tmp_path / "s.db")
    if kind == "not_sqlite":
        path.write_text("combination,dx_1\n1,2\n" * 100)
    if kind == "foreign_sqlite":
        conn = sqlite3.connect(path)
        conn.execute("CREATE TABLE other (a)")
        conn.commit()
        conn.close()
    with pytest.raises(DesignError) as err:
        Store(path, readonly=kind == "readonly_missing")
    assert err.value.field == "store" and str(path) in str(err.value)
    if kind == "no_parent":
        assert not path.parent.exists()
