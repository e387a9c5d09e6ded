"""experiments.paper.claims: the paper's claims judged on what paper.curves, paper.table and paper.behaviour wrote
(CSV in, verdicts out; nothing is played)."""

import json

import numpy as np

from experiments.common import cli
from experiments.paper import claims
from experiments.paper import table as table_lib


def _table(folder, figures: dict[str, tuple], capped: tuple[tuple[str, str], ...] = ()) -> str:
    """A paper.table folder whose table.csv holds ``figures`` (Table I's layout: durations on L1, L2, T1, NNI, MSI),
    each duration with a 95 % interval of +-1 s; the (row, scenario) cells of ``capped`` have 10 % of their episodes
    at the cap."""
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
                    "truncated_fraction": 0.1 if (row, sc) in capped else 0.0,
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
    # the L1 rows alone: every claim that needs L2 says what it could not look at
    l1_only = {k: v for k, v in p.items() if not k.startswith("l2_")}
    got = _verdicts([f"table={_table(tmp_path / 'l1_only', l1_only)}"], tmp_path, capsys)
    assert got["own_scenario"] == "yes, intervals apart; partly measured (no L2 1/2 Sym on L2, L2 Asym on L2)"
    assert got["lower_msi"] == "yes; partly measured (no L2)"
    assert got["l2_generalise"] == got["nni_l2"] == got["asym_generalise"].split(";")[0].replace("yes", "not measured")
    # cells at the cap: a verdict that compared them names them (their means are lower bounds); others do not
    capped = _table(tmp_path / "capped", p, capped=(("l1_asym", "l1"), ("l1_asym", "t1")))
    got = _verdicts([f"table={capped}"], tmp_path, capsys)
    assert got["own_scenario"] == "yes, intervals apart; at the episode cap in part: L1 Asym on L1 (lower bounds)"
    assert got["asym_generalise"] == "yes; at the episode cap in part: L1 Asym on T1 (lower bounds)"
    assert got["l2_generalise"].endswith("at the episode cap in part: L1 Asym on T1, L1 Asym on L1 (lower bounds)")
    assert got["lower_msi"] == "yes" and got["nni_l2"] == "yes"
    # L1 1/2 Sym 1 s ahead of Asym: yes, but the intervals overlap
    close = {**p, "l1_sym": (105.5, *p["l1_sym"][1:])}
    assert _verdicts([f"table={_table(tmp_path / 'close', close)}"], tmp_path, capsys)["own_scenario"] == (
        "yes, intervals overlap"
    )


def _curves(folder, height: dict[float, float], best_at_60m: float | None = None) -> str:
    """A paper.curves folder: L1 and L2, the given ratios, 2 seeds, checkpoints at 10-60M control steps whose
    evaluations grow with the steps (to ``height[ratio]`` at 50M), the one at 60M (past the default ``within``) at
    ``best_at_60m`` where given."""
    rows = []
    for sc in ("l1", "l2"):
        for ratio, top in height.items():
            for seed in (0, 1):
                for m in (10, 20, 30, 40, 50, 60):
                    d = best_at_60m if m == 60 and best_at_60m is not None else top * m / 50 + seed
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
    # a ratio not run, and a budget the curves do not reach: partly measured, saying what is missing
    got = _verdicts(
        [f"curves={_curves(tmp_path / 'e', {r: v for r, v in paper_like.items() if r != 0.125})}", "within=80e6"],
        tmp_path,
        capsys,
    )
    assert (
        got["faster"]
        == "yes; partly measured (no L1 at 1/8, "
        + ", ".join(f"L1 at {n} past 60M" for n in ("0", "1/4", "1/2", "1"))
        + ", L2 at 1/8, "
        + ", ".join(f"L2 at {n} past 60M" for n in ("0", "1/4", "1/2", "1"))
        + ")"
    )
    assert got["best_ratios"].startswith("yes; partly measured (no L1 at 1/8, L1 at 1/4 past 60M")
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
    verdict = lambda name, nni, push=508, stood=True: _verdicts(
        [f"behaviour={_behaviour(tmp_path / name, nni, push, stood)}"], tmp_path, capsys
    )["nni_push"]
    nni = np.full(1000, 0.1)  # 5 s at 200 Hz, the push at 2.54 s
    nni[508:640] = 0.16  # +60 % for 0.66 s, then back
    assert verdict("a", nni) == "yes"
    stays = nni.copy()
    stays[508:] = 0.16  # it never falls back
    assert verdict("b", stays) == "no"
    small = np.full(1000, 0.1)
    small[508:640] = 0.13  # +30 %
    assert verdict("c", small) == "no"
    short = np.full(1000, 0.1)
    short[508:548] = 0.3  # a 0.2 s spike of +200 %: +80 % over the 0.5 s window's mean, so yes; half as long: no
    assert verdict("d", short) == "yes"
    short[528:548] = 0.1
    assert verdict("e", short) == "no"
    noisy = 0.1 + 0.08 * np.random.default_rng(0).standard_normal(1000).clip(-1, 1)  # raw 200 Hz noise, no rise
    assert verdict("f", noisy) == "no"
    assert verdict("g", nni[:600], stood=False) == "no"  # fell after the push
    assert verdict("h", nni[:400], stood=False) == claims.NOT_MEASURED  # fell before it
    assert verdict("i", np.zeros(1000)) == claims.NOT_MEASURED  # the kernel alone: no residuals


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
        (
            [f"curves={_curves(tmp_path / 'c1', {0.5: 1.0})},{_curves(tmp_path / 'c2', {0.5: 2.0})}"],
            "at ratio 0.5 again",
        ),
    ]:
        assert claims.main([*argv, f"out={tmp_path / 'out'}"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
        assert not (tmp_path / "out").exists()
