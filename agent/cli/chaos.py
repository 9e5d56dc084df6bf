"""``tendernet chaos``: fleets under named fault scenarios, checked by an independent observer."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from tendernet.agent.cli.app import app, err, fail, out

MAX_ROBOTS = 30  # real processes on one machine; the lab's subnet has room for 253
MAX_TASKS = 500


def _robots(value: int) -> int:
    if not 3 <= value <= MAX_ROBOTS:
        raise typer.BadParameter(f"must be in 3..{MAX_ROBOTS}, got {value}")
    return value


def _tasks(value: int) -> int:
    if not 1 <= value <= MAX_TASKS:
        raise typer.BadParameter(f"must be in 1..{MAX_TASKS}, got {value}")
    return value


def _runs(value: int) -> int:
    if not 1 <= value <= 10_000:
        raise typer.BadParameter(f"must be in 1..10000, got {value}")
    return value


def scenarios_of(text: str):
    """``all``, one name, or names separated by commas."""
    from tendernet.agent.chaos.scenarios import SCENARIOS, by_name

    if text == "all":
        return list(SCENARIOS)
    try:
        return [by_name(n.strip()) for n in text.split(",") if n.strip()]
    except KeyError as exc:
        raise typer.BadParameter(exc.args[0], param_hint="SCENARIO") from None


def results_table(results, title: str) -> Table:
    from tendernet.agent.chaos.campaign import summarize
    from tendernet.agent.chaos.scenarios import by_name

    table = Table(title=title)
    for col, just in (("scenario", "left"), ("runs", "right"), ("failed", "right"),
                      ("violations: runs [jobs]", "left"), ("recovery s p50/p99", "right"),
                      ("not rec.", "right"), ("first s p50", "right"), ("alloc s p50", "right"), ("today", "left")):
        table.add_column(col, justify=just, overflow="fold", no_wrap=col == "scenario")  # type: ignore[arg-type]
    for s in summarize(results):
        sc = by_name(s.scenario)
        if s.skipped and not s.runs:
            table.add_row(s.scenario, "0", "-", f"skipped: {s.skip_reason}", "-", "-", "-", "-", "")
            continue
        kinds = ", ".join(f"{k}: {n} [{s.jobs[k]}]" for k, n in sorted(s.violations.items())) or "-"
        rec = f"{s.recovery_p50}/{s.recovery_p99}" if sc.faults else "-"
        table.add_row(s.scenario, str(s.runs), str(s.failed), kinds, rec,
                      str(s.never_recovered) if sc.faults else "-", s.first_p50 if sc.faults else "-", s.allocate_p50,
                      "fails (issue 8)" if sc.known else "holds")
    table.caption = "recovery: fault to every job held once again, for good; first: held again the first time " \
                    "(a failing run may break again); alloc: order to every job held; " \
                    "`tendernet chaos --list` names what a failing scenario lacks"
    return table


@app.command()
def chaos(
    scenario: Annotated[str, typer.Argument(help="A scenario name, several separated by commas, or 'all' "
                                                 "(see --list).")] = "all",
    runs: Annotated[int, typer.Option(help="Runs per scenario (run i is seeded SEED + i).", callback=_runs)] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the first run: instance, victims, message faults.")] = 1,
    robots: Annotated[int, typer.Option(help="Agent processes per run.", callback=_robots)] = 5,
    tasks: Annotated[int, typer.Option(help="Jobs in the run's one order.", callback=_tasks)] = 24,
    keep: Annotated[Path, typer.Option(help="Where failing runs are kept (logs, journals, timeline, the "
                                            "command that replays them).")] = Path(".tendernet/chaos"),
    list_: Annotated[bool, typer.Option("--list", help="List the scenarios and exit.")] = False,
) -> None:
    """Run fleets under fault scenarios; check that every job stays held by exactly one live robot."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from tendernet.agent.chaos.campaign import campaign

    chosen = scenarios_of(scenario)
    if list_:
        for sc in chosen:
            today = f"  [expected to fail today: {sc.known}]" if sc.known else ""
            out.print(f"{sc.name:24s} {sc.about}; {sc.describe()}{today}", highlight=False, markup=False,
                      soft_wrap=True)
        return
    if not chosen:
        fail("no scenario named", code=2)
    total = len(chosen) * runs
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, transient=True) as progress:
        bar = progress.add_task(f"chaos: {chosen[0].name} seed {seed}", total=total)

        def done(res) -> None:
            progress.advance(bar)
            if res.skipped:
                progress.console.print(f"{res.scenario} seed {res.seed}: skipped ({res.skipped})", highlight=False,
                                       markup=False)
            elif not res.ok:
                kinds = ", ".join(f"{k}={n}" for k, n in sorted(res.violations.items()))
                progress.console.print(f"{res.scenario} seed {res.seed}: VIOLATED {kinds}; kept in {res.kept}; "
                                       f"replay: {res.replay}", highlight=False, markup=False, soft_wrap=True)
            nxt = progress.tasks[0].completed
            if nxt < total:
                sc = chosen[int(nxt) // runs]
                progress.update(bar, description=f"chaos: {sc.name} seed {seed + int(nxt) % runs}")

        results = campaign(chosen, runs, seed, robots, tasks, keep, on_run=done)
    out.print(results_table(results, f"tendernet chaos: {robots} robots, {tasks} jobs, {runs} run(s) per scenario "
                                     f"from seed {seed}"))
    failed = [r for r in results if not r.ok and not r.skipped]
    if failed:
        fail(f"{len(failed)} of {len(results)} runs broke the invariant; their logs and replay commands are in {keep}")
