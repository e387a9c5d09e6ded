"""The paper's claims, one by one, judged on our figures (Kasaei et al., Sec. V): yes, no, or not measured, with our
numbers beside the paper's and the rule that decided.

    python -m experiments.paper.claims curves=results/curves_l1,results/curves_l2 table=results/table \
        behaviour=results/behaviour out=results/claims

Reads what the paper's commands wrote: ``curves`` (folders of ``experiments.paper.curves``: ``curves.csv``, every
seed's deterministic evaluation at every kept checkpoint; Fig. 5), ``table`` (a folder of ``experiments.paper.table``:
``table.csv``; Table I) and ``behaviour`` (a folder of ``experiments.paper.behaviour``: ``behaviour.csv``; Fig. 6).
Each may be left empty; a claim whose figures are missing is "not measured". Nothing is played here: this reads
CSVs and runs in a second.

The rules (the paper's wording first; sections by their titles in Sec. V, "Simulations"):

- *faster*: "the asymmetric and 1/8 symmetry configurations needed 100M time steps to reach a plateau" (Performance
  analysis, Fig. 5): per scenario, each ratio's deterministic evaluations averaged over its seeds, then over its
  checkpoints of at most ``within`` control steps (the curve's mean height); yes where every ratio of 1/4, 1/2 and 1
  is above both 0 and 1/8, in every scenario.
- *best ratios*: "for the configurations that included data augmentation, the best performing ratios were 1/4 and
  1/2" (Performance analysis): per scenario, each augmented ratio's best seed by its last evaluation within
  ``within`` (``paper.curves``' ``best.json`` rule, Table I's models); yes where both 1/4 and 1/2 are above every
  other augmented ratio (1/8, 1).
- *own scenario*: "the symmetry enhanced models were able to perform better in the scenarios where they learned"
  (Sec. VI): Table I, 1/2 Sym outlasts Asym in its training scenario, for L1 and for L2.
- *L2 generalise*: "the last two models that learned on L2 were able to generalise successfully when tested on L1 or
  T1 [...] the models that learned on L1 did not" (Performance analysis): per ratio, on T1 (new to both) the L2
  model outlasts the L1 model; and the L2 model keeps more of its own scenario's duration on L1 than the L1 model
  keeps of its own on L2 (duration elsewhere / duration at home: L2 is the harder ground, so the two are not
  compared head on).
- *Asym generalise*: "while testing in distinct scenarios, the asymmetrical models generalised better" (Performance
  analysis): per training scenario, Asym's mean duration over the two scenarios it did not train on exceeds 1/2
  Sym's.
- *lower MSI*: "the models which were learned using the data augmentation method obtained a lower MSI value"
  (Symmetry analysis): 1/2 Sym's MSI (sampled actions, the paper's definition) below Asym's, for L1 and for L2.
- *NNI L2*: "L2 and L2 Sym require additional effort [...] applying larger residuals" (Performance analysis): each
  L2 model's NNI above the L1 model's of the same ratio.
- *NNI push*: "after triggering the external push, the network's influence rises 50 % [...] After returning to a
  normal state, the NNI is smoothly reduced" (Optimised policy behaviour analysis, Fig. 6): the robot stood; the mean
  NNI over the 0.5 s after the push is at least 1.5 x its mean before; its mean over the episode's last second (at
  least 1 s after the push) is below the midpoint of the two. Not measured for a policy without residuals (the
  kernel alone) or a robot that fell before the push.

A verdict that rests on part of what the claim covers (a scenario, a ratio or a cell missing; a curve that ends
before 0.9 x ``within``) says "partly measured" and what is missing. A comparison of two Table I cells says whether
their 95 % intervals are apart, and names the cells it compared whose episodes reached the cap (``truncated_fraction``
above 0: their means are lower bounds, so a cell that lost the comparison might not have lost it without the cap).
Writes ``out/claims.md`` (the table), ``out/claims.json`` and one JSON line (also ``out/summary.json``). Bad input
prints one line and exits with code 2, writing nothing.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import ml_collections
import numpy as np

from experiments import sweep as sweep_lib
from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from experiments.paper import table as table_lib
from ppo.settings import floats, setting, text

RATIO_NAMES = {0.0: "0", 0.125: "1/8", 0.25: "1/4", 0.5: "1/2", 1.0: "1"}  # short labels for the claims' text
RATIOS = tuple(sweep_lib.RATIO_NAMES)  # the paper's five ratios
SLOW, FAST = (0.0, 0.125), (0.25, 0.5, 1.0)  # the ratios that needed 100M steps, and the others (Fig. 5)
SCENARIOS = ("l1", "l2")  # the learning scenarios (Fig. 5, Table I's rows)
KINDS = {"asym": "Asym", "sym": "1/2 Sym"}  # Table I's rows: <training scenario>_<kind>
PUSH_WINDOW_S, LAST_S = 0.5, 1.0  # NNI push: the window after the push, the settled mean's at the end
NOT_MEASURED = "not measured"
FIG5 = "Sec. V, Performance analysis, Fig. 5"
TABLE = "Sec. V, Performance analysis, Table I"
# the section titles of Sec. V (the paper's .tex numbers its subsections A-E)
WHERE_MSI = "Sec. V, Symmetry analysis, Table I"
WHERE_PUSH = "Sec. V, Optimised policy behaviour analysis, Fig. 6"


@dataclasses.dataclass(frozen=True)
class Options:
    curves: str = setting("", text("comma-separated folders of experiments.paper.curves (empty: none)"), "Fig. 5")
    table: str = setting("", text("a folder of experiments.paper.table (empty: none)"), "Table I")
    behaviour: str = setting("", text("a folder of experiments.paper.behaviour (empty: none)"), "Fig. 6")
    within: float = setting(
        50e6,
        floats(0.0, special={0.0: "every checkpoint"}),
        "the curves' checkpoints of at most this many control steps count (the paper's tests: 50M)",
    )
    out: str = options.out("results/claims")


def defaults() -> ml_collections.ConfigDict:
    return options.defaults(Options)


def _read(folder: str, name: str, key: str, columns: Sequence[str], writer: str) -> list[dict[str, str]]:
    """The rows of ``folder/name``; ``ConfigError`` where it is missing or lacks a column."""
    path = Path(folder) / name
    if not path.is_file():
        raise ConfigError(f"{key}={folder!r} has no {name}; allowed: a folder written by {writer}")
    rows = cli.read_csv(path)
    missing = [c for c in columns if not rows or c not in rows[0]]
    if missing:
        raise ConfigError(f"{key}: {path} has no {', '.join(missing)} column or no row; allowed: {writer}'s {name}")
    return rows


def _number(row: dict[str, str], column: str) -> float | None:
    return float(row[column]) if row.get(column) not in (None, "") else None


def prepare(args: ml_collections.ConfigDict) -> tuple[Path, list[dict], list[dict], list[dict]]:
    out = cli.out_dir(args.out)
    curves: list[dict] = []
    if args.curves:
        for folder in cli.split_list("curves", args.curves):
            got = _read(folder, "curves.csv", "curves", ("scenario", "ratio", "seed_index", "control_steps",
                        "mean_duration_s"), "experiments.paper.curves")  # fmt: skip
            configs = {(r["scenario"], float(r["ratio"])) for r in got}
            twice = sorted(configs & {(c["scenario"], c["ratio"]) for c in curves})
            if twice:
                sc, ratio = twice[0]
                raise ConfigError(
                    f"curves: {folder!r} has {sc} at ratio {ratio:g} again; allowed: folders of other "
                    "configurations (a configuration's seeds are one run's)"
                )
            curves += [
                {
                    "scenario": r["scenario"],
                    "ratio": float(r["ratio"]),
                    "seed": int(r["seed_index"]),
                    "steps": float(r["control_steps"]),
                    "duration": float(r["mean_duration_s"]),
                }
                for r in got
            ]
    table: list[dict] = []
    if args.table:
        got = _read(args.table, "table.csv", "table", ("row", "scenario", "mean_duration_s", "ci95_lo_s",
                    "ci95_hi_s", "nni", "msi_stochastic"), "experiments.paper.table")  # fmt: skip
        table = [
            {
                "row": r["row"],
                "scenario": r["scenario"],
                "duration": float(r["mean_duration_s"]),
                "ci": (float(r["ci95_lo_s"]), float(r["ci95_hi_s"])),
                "nni": _number(r, "nni"),
                "msi": _number(r, "msi_stochastic"),
                "capped": _number(r, "truncated_fraction") or 0.0,
            }
            for r in got
        ]
    behaviour: list[dict] = []
    if args.behaviour:
        got = _read(args.behaviour, "behaviour.csv", "behaviour", ("t_s", "nni"), "experiments.paper.behaviour")
        summary = Path(args.behaviour) / "summary.json"
        if not summary.is_file():
            raise ConfigError(f"behaviour={args.behaviour!r} has no summary.json; allowed: experiments.paper.behaviour")
        meta = json.loads(summary.read_text())
        behaviour = [{"t": float(r["t_s"]), "nni": float(r["nni"]), **meta} for r in got]
    return out, curves, table, behaviour


def _claim(key: str, claim: str, where: str, verdict: str, ours: str, paper: str) -> dict[str, str]:
    return {"key": key, "claim": claim, "where": where, "verdict": verdict, "ours": ours, "paper": paper}


def _yes(holds: bool, apart: bool | None = None, missing: Sequence[str] = (), capped: Sequence[str] = ()) -> str:
    """yes / no; with ``apart``, whether every compared pair's 95 % intervals are apart; with ``missing``, what the
    verdict could not look at; with ``capped``, the compared cells whose means the episode cap bounds from below."""
    word = "yes" if holds else "no"
    if apart is not None:
        word += f", {'intervals apart' if apart else 'intervals overlap'}"
    if capped:
        word += f"; at the episode cap in part: {', '.join(capped)} (lower bounds)"
    return word + (f"; partly measured (no {', '.join(missing)})" if missing else "")


def _s(seconds: float) -> str:
    """A duration for the table: one decimal from 10 s up, two below (4.95 s is not "4.9")."""
    return f"{seconds:.1f} s" if seconds >= 10 else f"{seconds:.2f} s"


def _name(ratio: float) -> str:
    return RATIO_NAMES.get(ratio, f"{ratio:g}")


def _per_ratio(curves: list[dict], within: float) -> dict[str, dict[float, dict[str, float]]]:
    """Per scenario and ratio: the curve's mean height (seed means over checkpoints within ``within``), the best
    seed's last evaluation within it, and the last checkpoint's control steps."""
    out: dict[str, dict[float, dict[str, float]]] = {}
    for sc in dict.fromkeys(c["scenario"] for c in curves):
        for ratio in sorted({c["ratio"] for c in curves if c["scenario"] == sc}):
            rows = [
                c
                for c in curves
                if c["scenario"] == sc and c["ratio"] == ratio and (not within or c["steps"] <= within)
            ]
            if not rows:
                continue
            steps = sorted({c["steps"] for c in rows})
            height = float(np.mean([np.mean([c["duration"] for c in rows if c["steps"] == s]) for s in steps]))
            last = {}
            for c in rows:  # each seed's last checkpoint within the budget
                if c["seed"] not in last or c["steps"] > last[c["seed"]]["steps"]:
                    last[c["seed"]] = c
            best = max(c["duration"] for c in last.values())
            out.setdefault(sc, {})[ratio] = {"height": height, "best": best, "last": steps[-1]}
    return out


def curve_claims(curves: list[dict], within: float) -> list[dict[str, str]]:
    ratios = _per_ratio(curves, within)
    budget = f"{within / 1e6:g}M control steps" if within else "every checkpoint"
    faster, best, missing_f, missing_b = [], [], [], []
    for sc in SCENARIOS:
        got = ratios.get(sc, {})
        # (ratio, what is missing of it): not run, or its curve ends before the budget
        gaps = [(r, f"{sc.upper()} at {_name(r)}") for r in RATIOS if r not in got]
        gaps += [(r, f"{sc.upper()} at {_name(r)} past {v['last'] / 1e6:g}M") for r, v in got.items()
                 if within and v["last"] < 0.9 * within]  # fmt: skip
        text_of = lambda what, rs: ", ".join(f"{_name(r)} {_s(got[r][what])}" for r in rs)
        if any(r in got for r in SLOW) and any(r in got for r in FAST):
            holds = min(got[r]["height"] for r in FAST if r in got) > max(got[r]["height"] for r in SLOW if r in got)
            faster.append((holds, f"{sc.upper()}: {text_of('height', got)}"))
            missing_f += [g for _, g in gaps]
        else:
            missing_f.append(f"{sc.upper()} curves of both groups")
        augmented = [r for r in got if r > 0]
        if 0.25 in got and 0.5 in got and len(augmented) >= 3:
            others = [got[r]["best"] for r in augmented if r not in (0.25, 0.5)]
            holds = min(got[0.25]["best"], got[0.5]["best"]) > max(others)
            best.append((holds, f"{sc.upper()}: {text_of('best', augmented)}"))
            missing_b += [g for r, g in gaps if r > 0]
        else:
            missing_b.append(f"{sc.upper()} curves of 1/4, 1/2 and another augmented ratio")
    return [
        _claim(
            "faster",
            "the augmented ratios 1/4, 1/2 and 1 learn faster than 0 and 1/8",
            FIG5,
            _yes(all(h for h, _ in faster), missing=missing_f) if faster else NOT_MEASURED,
            "; ".join(t for _, t in faster) + f" (each curve's mean height within {budget})" if faster else "",
            "0 and 1/8 needed 100M steps to reach a plateau; most optimisations ran for 50M",
        ),
        _claim(
            "best_ratios",
            "among the augmented ratios, 1/4 and 1/2 are the best",
            FIG5,
            _yes(all(h for h, _ in best), missing=missing_b) if best else NOT_MEASURED,
            "; ".join(t for _, t in best) + f" (each ratio's best seed at its last checkpoint within {budget})"
            if best
            else "",
            "1/4 and 1/2, with similar results",
        ),
    ]


def _cells(table: list[dict]) -> dict[tuple[str, str], dict]:
    return {(r["row"], r["scenario"]): r for r in table}


def _apart(a: dict, b: dict) -> bool:
    """Whether the 95 % intervals of two cells do not overlap."""
    return a["ci"][0] > b["ci"][1] or b["ci"][0] > a["ci"][1]


def _paper(row: str, column: str) -> float:
    """Table I's figure (``experiments.paper.table.PAPER``): a scenario's duration, or ``nni`` / ``msi`` (not of the
    baseline row, which has none)."""
    values = table_lib.PAPER[row]
    index = {**{c: i for i, c in enumerate(table_lib.COLUMNS)}, "nni": 3, "msi": 4}[column]
    value = values[index]
    assert value is not None, (row, column)
    return value


def _label(row: str, sc: str) -> str:
    return f"{table_lib.ROW_NAMES[row]} on {sc.upper()}"


def _missing(cells: dict, needed: Sequence[tuple[str, str]]) -> list[str]:
    return [_label(*c) for c in dict.fromkeys(needed) if c not in cells]


def _capped(cells: dict, compared: Sequence[tuple[str, str]]) -> list[str]:
    """The compared cells (measured ones) with episodes cut at the cap: their means are lower bounds."""
    return [_label(*c) for c in dict.fromkeys(compared) if c in cells and cells[c]["capped"] > 0]


def table_claims(table: list[dict]) -> list[dict[str, str]]:
    cells = _cells(table)
    d = lambda row, sc: cells[(row, sc)]["duration"]
    out = []

    # own scenario: 1/2 Sym > Asym where each learned
    pairs = [((f"{sc}_sym", sc), (f"{sc}_asym", sc)) for sc in SCENARIOS]
    measured = [(a, b) for a, b in pairs if a in cells and b in cells]
    out.append(
        _claim(
            "own_scenario",
            "the 1/2 Sym models outlast the Asym models in the scenario where they learned",
            "Sec. VI; " + TABLE,
            _yes(
                all(d(*a) > d(*b) for a, b in measured),
                all(_apart(cells[a], cells[b]) for a, b in measured),
                _missing(cells, [c for p in pairs for c in p]),
                _capped(cells, [c for p in measured for c in p]),
            )
            if measured
            else NOT_MEASURED,
            "; ".join(f"{_label(*a)} {_s(d(*a))} against {_label(*b)} {_s(d(*b))}" for a, b in measured),
            "; ".join(f"{_label(*a)} {_s(_paper(*a))} against {_label(*b)} {_s(_paper(*b))}" for a, b in pairs),
        )
    )

    # L2 generalise: per kind, on T1 head on; and each model's duration elsewhere over its own
    holds, apart, ours, paper, needed = [], [], [], [], []
    for kind, name in KINDS.items():
        l1, l2 = f"l1_{kind}", f"l2_{kind}"
        t1 = ((l2, "t1"), (l1, "t1"))
        needed += list(t1)
        paper.append(f"{name} on T1: L2 {_s(_paper(*t1[0]))} against L1 {_s(_paper(*t1[1]))}")
        if all(c in cells for c in t1):
            holds.append(d(*t1[0]) > d(*t1[1]))
            apart.append(_apart(cells[t1[0]], cells[t1[1]]))
            ours.append(f"{name} on T1: L2 {_s(d(*t1[0]))} against L1 {_s(d(*t1[1]))}")
        cross = [(l2, "l1"), (l2, "l2"), (l1, "l2"), (l1, "l1")]
        needed += cross
        keep = lambda value: f"{value(l2, 'l1') / value(l2, 'l2'):.2f} against {value(l1, 'l2') / value(l1, 'l1'):.2f}"
        paper.append(f"{name}, kept elsewhere (L2 model on L1, L1 model on L2): {keep(_paper)}")
        if all(c in cells for c in cross):
            holds.append(d(l2, "l1") / d(l2, "l2") > d(l1, "l2") / d(l1, "l1"))
            ours.append(f"{name}, kept elsewhere (L2 model on L1, L1 model on L2): {keep(d)}")
    out.append(
        _claim(
            "l2_generalise",
            "the L2 models generalise to L1 and T1 better than the L1 models to L2 and T1",
            TABLE,
            _yes(all(holds), all(apart) if apart else None, _missing(cells, needed), _capped(cells, needed))
            if holds
            else NOT_MEASURED,
            "; ".join(ours),
            "; ".join(paper),
        )
    )

    # Asym generalise: per training scenario, the mean over its two unseen scenarios
    comps, ours, paper, needed = [], [], [], []
    for sc in SCENARIOS:
        unseen = [c for c in table_lib.COLUMNS if c != sc]
        a, s = f"{sc}_asym", f"{sc}_sym"
        where = "/".join(c.upper() for c in unseen)
        pmean = lambda row: float(np.mean([_paper(row, c) for c in unseen]))
        paper.append(f"{sc.upper()} models on {where}: Asym {_s(pmean(a))} against 1/2 Sym {_s(pmean(s))}")
        needed += [(r, c) for r in (a, s) for c in unseen]
        if all((r, c) in cells for r in (a, s) for c in unseen):
            mean = lambda row: float(np.mean([d(row, c) for c in unseen]))
            comps.append(mean(a) > mean(s))
            ours.append(f"{sc.upper()} models on {where}: Asym {_s(mean(a))} against 1/2 Sym {_s(mean(s))}")
    out.append(
        _claim(
            "asym_generalise",
            "the Asym models generalise better than the 1/2 Sym models to the scenarios they did not learn in",
            TABLE,
            _yes(all(comps), missing=_missing(cells, needed), capped=_capped(cells, needed)) if comps else NOT_MEASURED,
            "; ".join(ours),
            "; ".join(paper),
        )
    )

    # lower MSI, NNI L2: each row's value in its own scenario (as Table I gives them)
    def own(row: str, what: str) -> float | None:
        cell = cells.get((row, row.split("_")[0]))
        return None if cell is None else cell[what]

    def values_claim(key: str, claim: str, where: str, what: str, pairs: list[tuple[str, str, str]], fmt: str):
        """Each (label, lower row, higher row): the first row's ``what`` below the second's."""
        got = [(label, own(lo, what), own(hi, what)) for label, lo, hi in pairs]
        measured = [(label, lo, hi) for label, lo, hi in got if lo is not None and hi is not None]
        missing = [label for label, lo, hi in got if lo is None or hi is None]
        return _claim(
            key,
            claim,
            where,
            _yes(all(lo < hi for _, lo, hi in measured), missing=missing) if measured else NOT_MEASURED,
            "; ".join(fmt.format(label=label, lo=lo, hi=hi) for label, lo, hi in measured),
            "; ".join(fmt.format(label=label, lo=_paper(lo, what), hi=_paper(hi, what)) for label, lo, hi in pairs),
        )

    out.append(
        values_claim(
            "lower_msi",
            "the 1/2 Sym models have a lower MSI than the Asym models",
            WHERE_MSI,
            "msi",
            [(sc.upper(), f"{sc}_sym", f"{sc}_asym") for sc in SCENARIOS],
            "{label}: 1/2 Sym {lo:.2f} against Asym {hi:.2f}",
        )
    )
    out.append(
        values_claim(
            "nni_l2",
            "the L2 models have a larger NNI than the L1 models",
            TABLE,
            "nni",
            [(name, f"l1_{k}", f"l2_{k}") for k, name in KINDS.items()],
            "{label}: L2 {hi:.3f} against L1 {lo:.3f}",
        )
    )
    return out


def behaviour_claim(behaviour: list[dict]) -> dict[str, str]:
    claim = "the network's influence rises by half after a push and falls back"
    paper = "NNI below 0.2 before, +50 % after, then smoothly reduced"
    if not behaviour:
        return _claim("nni_push", claim, WHERE_PUSH, NOT_MEASURED, "", paper)
    meta = behaviour[0]
    nni = np.asarray([r["nni"] for r in behaviour])
    t = np.asarray([r["t"] for r in behaviour])
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.005
    k = int(meta["push_step"])
    who = f"{meta.get('model')} on {str(meta.get('scenario')).upper()}"
    before = float(nni[:k].mean()) if 0 < k < len(nni) else 0.0
    if before <= 0:  # the kernel alone (no residuals), or a robot that fell before the push
        why = "no NNI before the push" if k < len(nni) else "the robot fell before the push"
        return _claim("nni_push", claim, WHERE_PUSH, NOT_MEASURED, f"{who}: {why}", paper)
    after = float(nni[k : k + int(round(PUSH_WINDOW_S / dt))].mean())
    settled_from = max(len(nni) - int(round(LAST_S / dt)), k + int(round(LAST_S / dt)))
    settled = float(nni[settled_from:].mean()) if settled_from < len(nni) else None
    stood = bool(meta.get("stood"))
    ours = f"{who}: NNI {before:.3f} before, {after:.3f} ({after / before - 1:+.0%}) over the {PUSH_WINDOW_S:g} s after"
    ours += f", {settled:.3f} over the last {LAST_S:g} s" if settled is not None else ""
    ours += "" if stood else "; the robot fell"
    if stood and settled is None:  # an episode too short to see the fall back
        return _claim("nni_push", claim, WHERE_PUSH, NOT_MEASURED, ours, paper)
    holds = stood and after >= 1.5 * before and settled is not None and settled < (before + after) / 2
    return _claim("nni_push", claim, WHERE_PUSH, _yes(holds), ours, paper)


def markdown(claims: list[dict[str, str]]) -> str:
    lines = [
        "# The paper's claims on our figures",
        "",
        "| claim | where | verdict | ours | the paper's |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {c['claim']} | {c['where']} | **{c['verdict']}** | {c['ours']} | {c['paper']} |" for c in claims]
    lines += ["", "The rules: `python -m experiments.paper.claims --help`.", ""]
    return "\n".join(lines)


def execute(args: ml_collections.ConfigDict, prepared) -> int:
    out, curves, table, behaviour = prepared
    claims = curve_claims(curves, args.within) + table_claims(table) + [behaviour_claim(behaviour)]
    out.mkdir(parents=True, exist_ok=True)
    (out / "claims.json").write_text(json.dumps(claims, indent=2) + "\n")
    (out / "claims.md").write_text(markdown(claims))
    cli.emit({"claims": {c["key"]: c["verdict"] for c in claims}}, out)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return cli.run(__doc__, Options, prepare, execute, argv)


if __name__ == "__main__":
    sys.exit(main())
