"""experiments.paper.claims: the paper's claims judged on what paper.curves, paper.table and paper.behaviour wrote
(CSV in, verdicts out; nothing is played)."""

import json

import numpy as np

from experiments.common import cli
from experiments.paper import claims
from experiments.paper import table as table_lib


def _table(folder, figures: dict[str, tuple]) -> str:
    """A paper.table folder whose table.csv holds ``figures`` (Table I's layout: durations on L1, L2, T1, NNI, MSI),
    each duration with a 95 % interval of +-1 s."""
    rows = []
    for row, (l1, l2, t1, nni, msi) in figures.items():
        for sc, d in zip(table_lib.COLUMNS, (l1, l2, t1)):
            own = row.startswith(sc + "_")
            rows.append(
                {
                    "row": row,
                    "model": row,
                    "scenario": sc,
                    "mean_duration_s": d,
                    "ci95_lo_s": d - 1,
                    "ci95_hi_s": d + 1,
                    "truncated_fraction": 0.0,
                    "nni": nni if own or nni is None else nni * 2,  # the own scenario's is Table I's
                    "msi_deterministic": "",
                    "msi_stochastic": "" if msi is None else (msi if own else 9.9),
                }
            )
    folder.mkdir()
    cli.write_csv(folder / "table.csv", rows)
    return str(folder)


def _verdicts(argv: list[str], tmp_path, capsys) -> dict[str, str]:
    assert claims.main([*argv, f"out={tmp_path / 'out'}"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    saved = json.loads((tmp_path / "out" / "claims.json").read_text())
    assert {c["key"]: c["verdict"] for c in saved} == line["claims"]
    md = (tmp_path / "out" / "claims.md").read_text()
    assert all(c["claim"] in md and c["verdict"] in md for c in saved)
    return line["claims"]


def test_the_papers_table_i_bears_out_every_table_claim_and_swapped_rows_do_not(tmp_path, capsys):
    table = _table(tmp_path / "paper", table_lib.PAPER)
    got = _verdicts([f"table={table}"], tmp_path, capsys)
    assert got["own_scenario"] == "yes, intervals apart"
    assert got["l2_generalise"] == "yes, intervals apart"
    assert got["asym_generalise"] == "yes" and got["lower_msi"] == "yes" and got["nni_l2"] == "yes"
    assert got["faster"] == got["best_ratios"] == got["nni_push"] == claims.NOT_MEASURED
    saved = {c["key"]: c for c in json.loads((tmp_path / "out" / "claims.json").read_text())}
    assert "L1 1/2 Sym on L1 202.2 s against L1 Asym on L1 104.5 s" in saved["own_scenario"]["ours"]
    assert saved["own_scenario"]["paper"].startswith("L1 1/2 Sym on L1 202.2 s")
    # 1/2 Sym and Asym swapped: the claims that tell them apart turn; the L1/L2 ones stand
    p = table_lib.PAPER
    swapped = {**p, "l1_sym": p["l1_asym"], "l1_asym": p["l1_sym"], "l2_sym": p["l2_asym"], "l2_asym": p["l2_sym"]}
    got = _verdicts([f"table={_table(tmp_path / 'swapped', swapped)}"], tmp_path, capsys)
    assert got["own_scenario"] == "no, intervals apart" and got["lower_msi"] == "no"
    assert got["asym_generalise"] == "no" and got["l2_generalise"].startswith("yes") and got["nni_l2"] == "yes"
    # L1 1/2 Sym 1 s ahead of Asym: yes, but the intervals overlap
    close = {**p, "l1_sym": (105.5, *p["l1_sym"][1:])}
    assert _verdicts([f"table={_table(tmp_path / 'close', close)}"], tmp_path, capsys)["own_scenario"] == (
        "yes, intervals overlap"
    )


def _curves(folder, height: dict[float, float], best_at_60m: float = 0.0) -> str:
    """A paper.curves folder: L1 and L2, the five ratios, 2 seeds, checkpoints at 10-50M control steps whose
    evaluations grow with the steps to ``height[ratio]``, and one at 60M (past ``within``) at ``best_at_60m``."""
    rows = []
    for sc in ("l1", "l2"):
        for ratio, top in height.items():
            for seed in (0, 1):
                for m in (10, 20, 30, 40, 50, 60):
                    d = best_at_60m if m == 60 else top * m / 50 + seed
                    rows.append(
                        {"config": f"{sc}_sym{ratio}", "scenario": sc, "ratio": ratio, "seed_index": seed,
                         "control_steps": int(m * 1e6), "mean_duration_s": d}
                    )  # fmt: skip
    folder.mkdir()
    cli.write_csv(folder / "curves.csv", rows)
    return str(folder)


def test_the_curves_decide_faster_and_the_best_ratios_within_the_budget(tmp_path, capsys):
    paper_like = {0.0: 50.0, 0.125: 60.0, 0.25: 100.0, 0.5: 110.0, 1.0: 80.0}
    got = _verdicts([f"curves={_curves(tmp_path / 'a', paper_like, best_at_60m=1e4)}"], tmp_path, capsys)
    assert got["faster"] == "yes" and got["best_ratios"] == "yes"  # the 60M checkpoints do not count
    assert got["own_scenario"] == claims.NOT_MEASURED
    ratio_1_best = {**paper_like, 1.0: 120.0}
    got = _verdicts([f"curves={_curves(tmp_path / 'b', ratio_1_best)}"], tmp_path, capsys)
    assert got["faster"] == "yes" and got["best_ratios"] == "no"
    slow_ahead = {**paper_like, 0.125: 90.0}  # 1/8 above ratio 1's 80
    got = _verdicts([f"curves={_curves(tmp_path / 'c', slow_ahead)}"], tmp_path, capsys)
    assert got["faster"] == "no"
    # within=0: every checkpoint counts, and the 60M ones (1e4 s for every ratio) tie the best seeds
    got = _verdicts([f"curves={_curves(tmp_path / 'd', paper_like, best_at_60m=1e4)}", "within=0"], tmp_path, capsys)
    assert got["faster"] == "yes" and got["best_ratios"] == "no"


def _behaviour(folder, nni: np.ndarray, push_step: int, stood: bool) -> str:
    folder.mkdir()
    cli.write_csv(folder / "behaviour.csv", [{"t_s": i * 0.005, "nni": v} for i, v in enumerate(nni)])
    summary = {"model": "m", "scenario": "l2", "stood": stood, "push_step": push_step}
    (folder / "summary.json").write_text(json.dumps(summary) + "\n")
    return str(folder)


def test_the_push_claim_needs_a_rise_by_half_and_a_fall_back(tmp_path, capsys):
    nni = np.full(1000, 0.1)  # 5 s at 200 Hz, the push at 2.54 s
    nni[508:568] = 0.16  # +60 % for 0.3 s
    got = _verdicts([f"behaviour={_behaviour(tmp_path / 'a', nni, 508, True)}"], tmp_path, capsys)
    assert got["nni_push"] == "yes"
    stays = nni.copy()
    stays[508:] = 0.16  # it never falls back
    assert (
        _verdicts([f"behaviour={_behaviour(tmp_path / 'b', stays, 508, True)}"], tmp_path, capsys)["nni_push"] == "no"
    )
    small = np.full(1000, 0.1)
    small[508:568] = 0.13  # +30 %
    assert (
        _verdicts([f"behaviour={_behaviour(tmp_path / 'c', small, 508, True)}"], tmp_path, capsys)["nni_push"] == "no"
    )
    fell = _behaviour(tmp_path / "d", nni[:600], 508, False)
    assert _verdicts([f"behaviour={fell}"], tmp_path, capsys)["nni_push"] == "no"


def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "no_column").mkdir()
    (tmp_path / "no_column" / "curves.csv").write_text("scenario,ratio\nl1,0.5\n")
    for argv, needle in [
        ([f"curves={tmp_path / 'empty'}"], "has no curves.csv; allowed: a folder written by experiments.paper.curves"),
        ([f"table={tmp_path / 'empty'}"], "has no table.csv"),
        ([f"behaviour={tmp_path / 'empty'}"], "has no behaviour.csv"),
        ([f"curves={tmp_path / 'no_column'}"], "has no seed_index, control_steps, mean_duration_s column"),
        (["within=-1"], "within"),
    ]:
        assert claims.main([*argv, f"out={tmp_path / 'out'}"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
        assert not (tmp_path / "out").exists()
