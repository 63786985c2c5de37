"""Sweeps (Sobol, LHS, grid, over named variables) and the CLI: sample -> evaluate -> store export."""

import argparse

import numpy as np
import pytest

from tnmjx.design import baseline, variables
from tnmjx.errors import DesignError
from tnmjx.evaluate import Store, read_designs, sample
from tnmjx.evaluate.cli import add_commands


def _cli(argv):
    parser = argparse.ArgumentParser(prog="tnmjx")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.parametrize("method", ["sobol", "lhs", "random"])
def test_space_filling_samples_cover_the_whole_space(method):
    designs = sample(64, method=method, seed=5)
    assert len(designs) == 64 and designs == sample(64, method=method, seed=5)
    x = np.array([d.x for d in designs])
    assert (x >= variables.LOWER).all() and (x <= variables.UPPER).all()
    assert len({d.combination for d in designs}) > 30
    assert not any(d.bounds_exempt for d in designs)
    if method == "lhs":  # one point per stratum in every variable
        u = (x - variables.LOWER) / (variables.UPPER - variables.LOWER)
        assert all(len(set(np.floor(u[:, j] * 64).astype(int))) == 64 for j in range(17))


def test_named_variables_vary_and_the_rest_stay_fixed():
    base = baseline().replace(L_ct=1.0)
    designs = sample(16, method="sobol", vary=["L_net", "r_thread"], base=base)
    x = np.array([d.x for d in designs])
    moving = [variables.INDEX["L_net"], variables.INDEX["r_thread"]]
    fixed = [j for j in range(17) if j not in moving]
    np.testing.assert_array_equal(x[:, fixed], np.broadcast_to(np.array(base.x)[fixed], (16, 15)))
    assert np.ptp(x[:, moving], axis=0).min() > 0
    assert {d.combination for d in designs} == {base.combination}


def test_grid():
    designs = sample(30, method="grid", vary=["L_net", "m_MU", "combination"], combinations=[1, 5])
    assert len(designs) == 3 * 3 * 2  # 3 levels: 3^2 x 2 = 18 <= 30 < 4^2 x 2
    assert sorted({d["L_net"] for d in designs}) == [19.0, 22.0, 25.0]
    assert {d.combination for d in designs} == {1, 5}
    assert all(d.bounds_exempt == {"L_ct"} for d in designs), "the baseline's L_ct stays, exempt"
    with pytest.raises(DesignError, match="vary"):
        sample(4, vary=["L_nett"])
    with pytest.raises(DesignError, match="method"):
        sample(4, method="halton")


def test_cli_sample_evaluate_export(tmp_path, crash_keeps_old):
    import pyarrow.parquet as pq
    designs_csv, db = tmp_path / "designs.csv", tmp_path / "study.db"
    # aiming offsets only: one physics step, so the 4 designs are one batch of 4
    assert _cli(["sample", "4", "--method", "lhs", "--seed", "2", "--vary", "dx_1,dy_3,v_2",
                 "--fix", "L_ct=1.5", "--out", str(designs_csv)]) == 0
    designs = read_designs(designs_csv)
    assert len(designs) == 4 and all(d["L_ct"] == 1.5 for d in designs)
    argv = ["evaluate", str(designs_csv), "--store", str(db), "--t-end", "0.1", "--max-batch", "4", "--quiet",
            "--out", str(tmp_path / "results.csv")]
    assert _cli(argv) == 0
    assert _cli(argv) == 0  # resumed: all from the store
    crash_keeps_old(tmp_path / "results.csv", lambda: _cli(argv))  # --out is written atomically
    with Store(db) as st:
        assert len(st) == 4 and len(st.batches()) == 1
    assert (tmp_path / "results.csv").read_text().count("\n") == 5
    assert _cli(["store", "export", "--store", str(db), "--format", "parquet", "--out", str(tmp_path / "s.pq")]) == 0
    assert _cli(["store", "export", "--store", str(db), "--format", "csv", "--out", str(tmp_path / "s.csv")]) == 0
    assert pq.read_table(tmp_path / "s.pq").num_rows == 4
    assert (tmp_path / "s.csv").read_text().count("\n") == 5
    assert _cli(["store", "info", "--store", str(db)]) == 0
    with pytest.raises(DesignError, match="store"):
        _cli(["store", "export", "--store", str(tmp_path / "none.db"), "--out", str(tmp_path / "x.pq")])
