"""Malformed input is rejected with the row and field named, and nothing is written."""

import argparse

import pytest
from _evaluate_helpers import CountingSimulator, aiming_variants

from tnmjx.design import variables
from tnmjx.errors import DesignError
from tnmjx.evaluate import EvaluateConfig, RowError, Store, evaluate, read_designs, write_designs
from tnmjx.evaluate.cli import add_commands

HEADER = "combination," + ",".join(variables.NAMES)
GOOD = "1," + ",".join(["0"] * 12 + ["2.5", "0.001", "0.001", "22", "1.5"])


def _cli(argv):
    parser = argparse.ArgumentParser(prog="tnmjx")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def _with_row(bad: str) -> str:
    return "\n".join([HEADER, GOOD, GOOD.replace("22", "23"), bad, GOOD]) + "\n"


CASES = {
    "bad_value": (GOOD.replace("22", "twenty-two"), "L_net", "not a number"),
    "wrong_column_count": (GOOD + ",7", "columns", "19 values in a file of 18 columns"),
    "too_few_columns": (GOOD.rsplit(",", 1)[0], "columns", "17 values"),
    "out_of_bounds": (GOOD.replace("22", "30"), "L_net", "out of bounds"),
    "nan": (GOOD.replace(",1.5", ",nan"), "L_ct", "not finite"),
    "unknown_combination": ("181" + GOOD[1:], "combination", "unknown combination 181"),
    "empty_value": (GOOD.replace(",2.5,", ",,"), "m_MU", "empty value"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_csv_row_named_and_nothing_written(tmp_path, case):
    row, field, message = CASES[case]
    csv_path, db = tmp_path / "designs.csv", tmp_path / "study.db"
    csv_path.write_text(_with_row(row))
    with pytest.raises(RowError) as err:
        read_designs(csv_path)
    assert err.value.row == 3 and err.value.field == field
    assert "row 3" in str(err.value) and field in str(err.value) and message in str(err.value)
    with pytest.raises(RowError):
        _cli(["evaluate", str(csv_path), "--store", str(db), "--quiet", "--t-end", "0.1"])
    assert not db.exists(), "no store is created for a rejected file"


def test_bad_header_and_unreadable_files(tmp_path):
    p = tmp_path / "d.csv"
    p.write_text(HEADER.replace("L_net", "L_nett") + "\n" + GOOD + "\n")
    with pytest.raises(RowError, match="row 0, L_nett: unknown column"):
        read_designs(p)
    p.write_text(HEADER.replace(",L_ct", "") + "\n" + GOOD.rsplit(",", 1)[0] + "\n")
    with pytest.raises(RowError, match="L_ct: missing column"):
        read_designs(p)
    with pytest.raises(DesignError, match="designs: cannot read"):
        read_designs(tmp_path / "missing.csv")
    p.write_text(HEADER + "\n")
    with pytest.raises(DesignError, match="no designs"):
        read_designs(p)


def test_csv_round_trip_is_exact(tmp_path, crash_keeps_old):
    from tnmjx.design import baseline
    from tnmjx.evaluate import sample

    designs = sample(7, method="lhs", seed=3) + [baseline()]
    crash_keeps_old(tmp_path / "d.csv", lambda: write_designs(tmp_path / "d.csv", designs))
    assert read_designs(tmp_path / "d.csv") == designs


def test_unreadable_store_path_rejected_before_simulating(tmp_path):
    csv_path = tmp_path / "designs.csv"
    csv_path.write_text("\n".join([HEADER, GOOD]) + "\n")
    for bad in (tmp_path, tmp_path / "no" / "study.db"):
        with pytest.raises(DesignError) as err:
            _cli(["evaluate", str(csv_path), "--store", str(bad), "--quiet"])
        assert err.value.field == "store" and str(bad) in str(err.value)
    sim = CountingSimulator()
    with pytest.raises(DesignError, match="store"):
        evaluate(aiming_variants(2), store=tmp_path / "no" / "s.db", simulate_fn=sim)
    assert sim.calls == []


def test_bad_design_in_a_list_writes_nothing(tmp_path):
    sim = CountingSimulator()
    good = aiming_variants(3)
    bad_dict = good[0].to_dict()
    bad_dict["continuous"]["v_2"] = 9.0
    with Store(tmp_path / "s.db") as st:
        for bad, field in ((bad_dict, "designs[2].v_2"), ("not a design", "designs[2]")):
            with pytest.raises(DesignError) as err:
                evaluate([*good[:2], bad, good[2]], config=EvaluateConfig(max_batch=4), store=st, simulate_fn=sim)
            assert err.value.field == field
        assert len(st) == 0 and st.batches() == []
    assert sim.calls == []
