"""The paper's claims, one by one, judged on our figures (Kasaei et al., Sec. V): yes, no, or not measured, with our
numbers beside the paper's and the rule that decided.

    python -m experiments.paper.claims curves=results/curves_l1,results/curves_l2 table=results/table \
        behaviour=results/behaviour out=results/claims

Reads what the paper's commands wrote: ``curves`` (folders of ``experiments.paper.curves``: ``curves.csv``, every
seed's deterministic evaluation at every kept checkpoint; Fig. 5), ``table`` (a folder of ``experiments.paper.table``:
``table.csv``; Table I) and ``behaviour`` (a folder of ``experiments.paper.behaviour``: ``behaviour.csv``; Fig. 6).
Each may be left empty; a claim whose figures are missing is "not measured". Nothing is played here: this reads
CSVs and runs in a second.

The rules (the paper's wording first):

- *faster*: "the asymmetric and 1/8 symmetry configurations needed 100M time steps to reach a plateau" (Sec. V-A):
  per scenario, each ratio's deterministic evaluations averaged over its seeds, then over its checkpoints of at
  most ``within`` control steps (the curve's mean height, a discrete area under it); yes where every ratio of 1/4,
  1/2 and 1 is above both 0 and 1/8, in every scenario.
- *best ratios*: "the best performing ratios were 1/4 and 1/2" (Sec. V-A): per scenario, each ratio's best seed by
  its last evaluation within ``within`` (``paper.curves``' ``best.json`` rule, Table I's models); yes where 1/4 and
  1/2 are the top two, in every scenario with at least three ratios.
- *own scenario*: "the symmetry enhanced models were able to perform better in the scenarios where they learned"
  (Sec. VI): Table I, 1/2 Sym outlasts Asym in its training scenario, for L1 and for L2.
- *L2 generalise*: "the last two models that learned on L2 were able to generalise successfully when tested on L1 or
  T1 [...] the models that learned on L1 did not" (Sec. V-B): per ratio, the L2 model on L1 outlasts the L1 model
  on L2, and the L2 model on T1 outlasts the L1 model on T1.
- *Asym generalise*: "while testing in distinct scenarios, the asymmetrical models generalised better" (Sec. V-B):
  per training scenario, Asym's mean duration over the two scenarios it did not train on exceeds 1/2 Sym's.
- *lower MSI*: "the models which were learned using the data augmentation method obtained a lower MSI value"
  (Sec. V-E): 1/2 Sym's MSI (sampled actions, the paper's definition) below Asym's, for L1 and for L2.
- *NNI L2*: "L2 and L2 Sym require additional effort [...] applying larger residuals" (Sec. V-B): each L2 model's
  NNI above the L1 model's of the same ratio.
- *NNI push*: "after triggering the external push, the network's influence rises 50 % [...] After returning to a
  normal state, the NNI is smoothly reduced" (Sec. V-C, Fig. 6): the robot stood; the peak NNI in the 0.5 s after
  the push is at least 1.5 x its mean before; its mean over the episode's last second (at least 1 s after the push)
  is below the midpoint of the two.

Duration comparisons say whether the 95 % intervals are apart. Writes ``out/claims.md`` (the table), ``out/claims.json``
and one JSON line (also ``out/summary.json``). Bad input prints one line and exits with code 2, writing nothing.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import ml_collections
import numpy as np

from experiments.common import cli, options
from experiments.common.run_config import ConfigError
from experiments.paper import table as table_lib
from ppo.settings import floats, setting, text

RATIO_NAMES = {0.0: "0", 0.125: "1/8", 0.25: "1/4", 0.5: "1/2", 1.0: "1"}
SLOW, FAST = (0.0, 0.125), (0.25, 0.5, 1.0)  # the ratios that needed 100M steps, and the others (Sec. V-A)
KINDS = {"asym": "Asym", "sym": "1/2 Sym"}  # Table I's rows: <training scenario>_<kind>
PUSH_WINDOW_S, LAST_S = 0.5, 1.0  # NNI push: the peak's window after the push, the settled mean's at the end
NOT_MEASURED = "not measured"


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


def _yes(holds: bool, apart: bool | None = None) -> str:
    """yes / no, with whether every compared pair's 95 % intervals are apart (duration comparisons)."""
    word = "yes" if holds else "no"
    return word if apart is None else f"{word}, {'intervals apart' if apart else 'intervals overlap'}"


def _s(seconds: float) -> str:
    """A duration for the table: one decimal from 10 s up, two below (4.95 s is not "4.9")."""
    return f"{seconds:.1f} s" if seconds >= 10 else f"{seconds:.2f} s"


def _name(ratio: float) -> str:
    return RATIO_NAMES.get(ratio, f"{ratio:g}")


def _per_ratio(curves: list[dict], within: float) -> dict[str, dict[float, dict[str, float]]]:
    """Per scenario and ratio: the curve's mean height (seed means over checkpoints within ``within``) and the best
    seed's last evaluation within it."""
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
            out.setdefault(sc, {})[ratio] = {"height": height, "best": max(c["duration"] for c in last.values())}
    return out


def curve_claims(curves: list[dict], within: float) -> list[dict[str, str]]:
    ratios = _per_ratio(curves, within)
    budget = f"{within / 1e6:g}M control steps" if within else "every checkpoint"
    faster, best = [], []
    for sc, got in ratios.items():
        text_of = lambda what: ", ".join(f"{_name(r)} {_s(v[what])}" for r, v in got.items())
        if any(r in got for r in SLOW) and any(r in got for r in FAST):
            holds = min(got[r]["height"] for r in FAST if r in got) > max(got[r]["height"] for r in SLOW if r in got)
            faster.append((holds, f"{sc.upper()}: {text_of('height')}"))
        if len(got) >= 3 and 0.25 in got and 0.5 in got:
            top = sorted(got, key=lambda r: -got[r]["best"])[:2]
            best.append((set(top) == {0.25, 0.5}, f"{sc.upper()}: {text_of('best')}"))
    return [
        _claim(
            "faster",
            "the augmented ratios 1/4, 1/2 and 1 learn faster than 0 and 1/8",
            "Sec. V-A, Fig. 5",
            _yes(all(h for h, _ in faster)) if faster else NOT_MEASURED,
            "; ".join(t for _, t in faster) + f" (each curve's mean height within {budget})" if faster else "",
            "0 and 1/8 needed 100M steps to reach a plateau; the others 50M",
        ),
        _claim(
            "best_ratios",
            "1/4 and 1/2 are the best ratios",
            "Sec. V-A, Fig. 5",
            _yes(all(h for h, _ in best)) if best else NOT_MEASURED,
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


def _paper(row: str, column: str) -> float | None:
    """Table I's figure (``experiments.paper.table.PAPER``): a scenario's duration, or ``nni`` / ``msi``."""
    values = table_lib.PAPER[row]
    index = {**{c: i for i, c in enumerate(table_lib.COLUMNS)}, "nni": 3, "msi": 4}[column]
    return values[index]


def _duration_claim(cells: dict, key: str, claim: str, where: str, candidates: list) -> dict[str, str]:
    """Each candidate (first cell, second cell) says the first outlasts the second; those with both cells measured
    decide (yes where every one holds), with whether all their intervals are apart."""
    label = lambda row, sc: f"{table_lib.ROW_NAMES[row]} on {sc.upper()}"
    comps = [(a, b) for a, b in candidates if a in cells and b in cells]
    holds = all(cells[a]["duration"] > cells[b]["duration"] for a, b in comps)
    apart = all(_apart(cells[a], cells[b]) for a, b in comps)
    ours = "; ".join(
        f"{label(*a)} {_s(cells[a]['duration'])} against {label(*b)} {_s(cells[b]['duration'])}" for a, b in comps
    )
    paper = "; ".join(f"{label(*a)} {_paper(*a):g} s against {label(*b)} {_paper(*b):g} s" for a, b in candidates)
    return _claim(key, claim, where, _yes(holds, apart) if comps else NOT_MEASURED, ours, paper)


def table_claims(table: list[dict]) -> list[dict[str, str]]:
    cells = _cells(table)
    out = []

    # own scenario: 1/2 Sym > Asym where each learned
    candidates = [((f"{sc}_sym", sc), (f"{sc}_asym", sc)) for sc in ("l1", "l2")]
    out.append(
        _duration_claim(
            cells,
            "own_scenario",
            "the 1/2 Sym models outlast the Asym models in the scenario where they learned",
            "Sec. V-B, VI; Table I",
            candidates,
        )
    )
    # L2 generalise: per kind, the L2 model on L1 against the L1 model on L2, and both on T1
    candidates = [((f"l2_{k}", a), (f"l1_{k}", b)) for k in KINDS for a, b in (("l1", "l2"), ("t1", "t1"))]
    out.append(
        _duration_claim(
            cells,
            "l2_generalise",
            "the L2 models generalise to L1 and T1 better than the L1 models to L2 and T1",
            "Sec. V-B, Table I",
            candidates,
        )
    )

    # Asym generalise: per training scenario, the mean over its two unseen scenarios
    comps, ours, paper = [], [], []
    for sc in ("l1", "l2"):
        unseen = [c for c in table_lib.COLUMNS if c != sc]
        a, s = f"{sc}_asym", f"{sc}_sym"
        where = "/".join(c.upper() for c in unseen)
        pmean = lambda row: float(np.mean([_paper(row, c) or 0.0 for c in unseen]))  # every Table I duration is given
        paper.append(f"{sc.upper()} models on {where}: Asym {_s(pmean(a))} against 1/2 Sym {_s(pmean(s))}")
        if all((r, c) in cells for r in (a, s) for c in unseen):
            mean = lambda row: float(np.mean([cells[(row, c)]["duration"] for c in unseen]))
            comps.append(mean(a) > mean(s))
            ours.append(f"{sc.upper()} models on {where}: Asym {_s(mean(a))} against 1/2 Sym {_s(mean(s))}")
    out.append(
        _claim(
            "asym_generalise",
            "the Asym models generalise better than the 1/2 Sym models to the scenarios they did not learn in",
            "Sec. V-B, Table I",
            _yes(all(comps)) if comps else NOT_MEASURED,
            "; ".join(ours),
            "; ".join(paper),
        )
    )

    # lower MSI, NNI L2: the rows' own-scenario values
    def own(row: str, what: str) -> float | None:
        cell = cells.get((row, row.split("_")[0]))
        return None if cell is None else cell[what]

    msi = [(sc, own(f"{sc}_sym", "msi"), own(f"{sc}_asym", "msi")) for sc in ("l1", "l2")]
    msi = [(sc, s, a) for sc, s, a in msi if s is not None and a is not None]
    out.append(
        _claim(
            "lower_msi",
            "the 1/2 Sym models have a lower MSI than the Asym models",
            "Sec. V-E, Table I",
            _yes(all(s < a for _, s, a in msi)) if msi else NOT_MEASURED,
            "; ".join(f"{sc.upper()}: 1/2 Sym {s:.2f} against Asym {a:.2f}" for sc, s, a in msi),
            "; ".join(
                f"{sc.upper()}: 1/2 Sym {_paper(f'{sc}_sym', 'msi'):g} against Asym {_paper(f'{sc}_asym', 'msi'):g}"
                for sc in ("l1", "l2")
            ),
        )
    )
    nni = [(k, own(f"l2_{k}", "nni"), own(f"l1_{k}", "nni")) for k in KINDS]
    nni = [(k, b, a) for k, b, a in nni if b is not None and a is not None]
    out.append(
        _claim(
            "nni_l2",
            "the L2 models have a larger NNI than the L1 models",
            "Sec. V-B, Table I",
            _yes(all(b > a for _, b, a in nni)) if nni else NOT_MEASURED,
            "; ".join(f"{KINDS[k]}: L2 {b:.3f} against L1 {a:.3f}" for k, b, a in nni),
            "; ".join(
                f"{KINDS[k]}: L2 {_paper(f'l2_{k}', 'nni'):g} against L1 {_paper(f'l1_{k}', 'nni'):g}" for k in KINDS
            ),
        )
    )
    return out


def behaviour_claim(behaviour: list[dict]) -> dict[str, str]:
    claim = "the network's influence rises by half after a push and falls back"
    if not behaviour:
        return _claim("nni_push", claim, "Sec. V-C, Fig. 6", NOT_MEASURED, "", "NNI below 0.2 before, +50 % after")
    meta = behaviour[0]
    t = np.asarray([r["t"] for r in behaviour])
    nni = np.asarray([r["nni"] for r in behaviour])
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.005
    k = int(meta["push_step"])
    before = float(nni[:k].mean()) if k > 0 else float("nan")
    after = nni[k : k + int(round(PUSH_WINDOW_S / dt))]
    peak = float(after.max()) if len(after) else float("nan")
    settled_from = max(len(nni) - int(round(LAST_S / dt)), k + int(round(LAST_S / dt)))
    settled = float(nni[settled_from:].mean()) if settled_from < len(nni) else float("nan")
    stood = bool(meta.get("stood"))
    holds = stood and peak >= 1.5 * before and settled < (before + peak) / 2
    ours = (
        f"{meta.get('model')} on {str(meta.get('scenario')).upper()}: NNI {before:.3f} before, peak {peak:.3f} "
        f"({peak / before - 1:+.0%}) in the {PUSH_WINDOW_S:g} s after, {settled:.3f} over the last {LAST_S:g} s"
        + ("" if stood else "; the robot fell")
    )
    verdict = _yes(holds) if np.isfinite(settled) or not stood else NOT_MEASURED
    return _claim("nni_push", claim, "Sec. V-C, Fig. 6", verdict, ours, "NNI below 0.2 before, +50 % after")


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
