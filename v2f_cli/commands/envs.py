"""`v2f envs`: the environment presets and their objectives."""

from __future__ import annotations

from rich.table import Table

from v2f_cli.commands.console import print_json, stdout_console
from v2f_cli.commands.errors import user_errors
from v2f_cli.commands.options import TableOrJson, TableOrJsonFormat
from v2f_cli.envs.presets import MO_PREFIX, EnvPreset, all_presets


def presets_table(presets: list[EnvPreset]) -> Table:
    table = Table(title="Environment presets", show_lines=True)
    table.add_column("env", style="bold")
    table.add_column("simulator")
    table.add_column("objectives (name, label: phrase, direction)")
    for p in presets:
        objs = "\n".join(f"{o.name}, {o.short}: {o.phrase} ({o.direction})" for o in p.objectives)
        sim = p.gym_id if p.source != "toy" else "toy (closed-form CCS)"
        if p.envpool is not None:
            sim += "\n(also in EnvPool)"
        table.add_row(p.name, sim, objs)
    table.caption = f"Also: {MO_PREFIX}<id> for any MO-Gymnasium env (needs the 'mo' extra)."
    return table


@user_errors
def envs(output_format: TableOrJsonFormat = TableOrJson.table) -> None:
    """List the environment presets, each with its objectives."""
    presets = list(all_presets().values())
    if output_format is TableOrJson.json:
        print_json(
            [
                {
                    "name": p.name,
                    "description": p.description,
                    "source": p.source,
                    "gym_id": p.gym_id,
                    "envpool": p.envpool is not None,
                    "behaviour": p.behaviour.model_dump() if p.behaviour else None,
                    "objectives": [o.model_dump() for o in p.objectives],
                }
                for p in presets
            ]
        )
        return
    stdout_console().print(presets_table(presets))
