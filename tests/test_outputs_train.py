"""`v2f train`'s summary: the final bound as a user reads it (the absolute gap in
normalised units and what it means, Delta_r beside it as relative), on a real toy run,
an infinite bound, and a PPO run that has none."""

from __future__ import annotations

from rich.console import Console

from v2f_cli.commands.train import summary_table
from v2f_cli.registry.runs import RunFolder
from v2f_cli.report.bound_text import bound_meaning


def summary_lines(root, run, **changes) -> dict[str, str]:
    """The summary table's rows as ``{item: value}``, from a wide console (no wrapping);
    ``changes`` set fields of the run's summary first."""
    folder = RunFolder(root / run)
    record = folder.load()
    for key, value in changes.items():
        setattr(record.summary, key, value)
    console = Console(record=True, width=400)
    console.print(summary_table(record, folder.path))
    rows: dict[str, str] = {}
    for line in console.export_text().splitlines():
        cells = [c.strip() for c in line.strip()[1:-1].split("│")]
        if line.startswith("│") and len(cells) == 2:
            rows[cells[0]] = rows.get(cells[0], "") + cells[1]
    return rows


def test_the_bound_reads_in_normalised_units_with_delta_r_beside_it(runs):
    root, ccs, _ = runs
    summary = RunFolder(root / ccs).load().summary
    assert summary.delta_max is not None and summary.final_bound is not None
    rows = summary_lines(root, ccs)
    gap = f"{summary.delta_max:.5f}"
    assert rows["final Delta_max (whole simplex)"] == (
        f"{gap} normalised units (objective / its scale)"
    )
    meaning = rows["what it means"]
    assert meaning.startswith(
        f"AOLS's optimistic bound: no policy beats the best member of S by more than {gap} "
    )
    assert "at any weight on the normalised objectives, if each explored weight's" in meaning
    assert "'v2f ccs RUN --against OTHER' checks it" in meaning
    assert meaning == bound_meaning(summary.delta_max, True, summary.final_bound.converged)
    assert rows["Delta_r"] == (
        f"{summary.delta_r:.4f} (relative: Delta_max / |V_US| at the marginal weight)"
    )
    assert not any(item.startswith("final Delta_r") for item in rows)  # never alone
    assert rows["CCS members (S)"] == str(len(summary.ccs))


def test_a_large_delta_r_says_why_and_the_gap_comes_first(runs):
    """The issue's Ant run: Delta_r 4.68 read as a 468% gap; the gap was 3.67 units."""
    root, ccs, _ = runs
    rows = summary_lines(root, ccs, delta_max=3.67, delta_r=4.68)
    assert rows["final Delta_max (whole simplex)"].startswith("3.67000 normalised units")
    assert "by more than 3.67000 normalised units" in rows["what it means"]
    assert rows["Delta_r"].startswith("4.6800 (relative")
    assert "|V_US| at the marginal weight is 0.7842, less than the gap itself" in rows[""]


def test_an_infinite_bound_says_there_is_none_yet(runs):
    root, ccs, _ = runs
    rows = summary_lines(root, ccs, delta_max=None, delta_r=None)
    assert rows["final Delta_max (whole simplex)"] == "infinite"
    assert rows["what it means"].startswith("no bound yet at any weight on the normalised")
    assert "an extreme weight was never explored" in rows["what it means"]
    assert rows["Delta_r"].startswith("infinite (relative")


def test_a_ppo_run_says_it_has_no_bound(runs):
    root, _, ppo = runs
    rows = summary_lines(root, ppo)
    assert rows["final bound"] == "none: single-objective PPO keeps no CCS for AOLS to bound"
    assert not any("Delta" in item for item in rows)
