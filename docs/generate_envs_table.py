"""Regenerate the task table of docs/envs.md from the code: `python docs/generate_envs_table.py`.

The table sits between the BEGIN/END markers; `--check` exits non-zero when it is stale (a test
runs that).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

DOC = Path(__file__).with_name("envs.md")
BEGIN, END = "<!-- BEGIN TASK TABLE -->", "<!-- END TASK TABLE -->"


def _sizes(values: list[int]) -> str:
    """`9, 9, 8` -> `9 x2, 8`; equal sizes collapse to `9 (all)`."""
    if len(set(values)) == 1:
        return f"{values[0]} (all)"
    return ", ".join(str(v) for v in values)


def table() -> str:
    warnings.simplefilter("ignore")
    from mamujoco_pz import TASKS, parallel_env, task_id

    rows = [
        "| task id | scenario | agent_conf | agents | obs size per agent (obsk=1) "
        "| action size per agent | state size | episode limit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for scenario, conf in TASKS:
        env = parallel_env(scenario, conf)
        agents = env.possible_agents
        obs = [env.observation_space(a).shape[0] for a in agents]
        act = [env.action_space(a).shape[0] for a in agents]
        rows.append(
            f"| `{task_id(scenario, conf)}` | {scenario} | `{conf}` | {len(agents)} | "
            f"{_sizes(obs)} | {_sizes(act)} | {env.state_space.shape[0]} | {env.max_cycles} |"
        )
    return "\n".join(rows)


def render(doc: str) -> str:
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table()}\n{END}{tail}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if docs/envs.md is stale")
    args = parser.parse_args()
    doc = DOC.read_text()
    new = render(doc)
    if args.check:
        if new != doc:
            print("docs/envs.md is stale: run python docs/generate_envs_table.py", file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
