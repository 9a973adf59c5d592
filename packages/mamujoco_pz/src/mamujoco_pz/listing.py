"""The registered tasks as a table: ``python -m mamujoco_pz`` / ``mamujoco-pz`` print it, and
docs/envs.md holds the same table in Markdown (``docs/generate_envs_table.py``).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

COLUMNS = (
    "task id",
    "scenario",
    "agent_conf",
    "agents",
    "obs size per agent (obsk=1)",
    "action size per agent",
    "state size",
    "episode limit",
)


def _sizes(values: list[int]) -> str:
    """``9, 9, 8``; equal sizes collapse to ``9 (all)``."""
    if len(set(values)) == 1:
        return f"{values[0]} (all)"
    return ", ".join(str(v) for v in values)


def _row(tid: str, scenario: str, conf: str, env, episode_limit: int) -> tuple[str, ...]:
    agents = env.possible_agents
    obs = [env.observation_space(a).shape[0] for a in agents]
    act = [env.action_space(a).shape[0] for a in agents]
    return (
        tid,
        scenario,
        conf,
        str(len(agents)),
        _sizes(obs),
        _sizes(act),
        str(env.state_space.shape[0]),
        str(episode_limit),
    )


def task_rows(matrix_game: bool = True) -> list[tuple[str, ...]]:
    """One row of :data:`COLUMNS` per registered task, in :data:`mamujoco_pz.TASKS` order, then
    the matrix game (one step per episode)."""
    from mamujoco_pz import matrix_game_v0, parallel_env, task_id
    from mamujoco_pz.registration import MATRIX_GAME_ID, TASKS

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows = []
        for scenario, conf in TASKS:
            env = parallel_env(scenario, conf)
            rows.append(_row(task_id(scenario, conf), scenario, conf, env, env.max_cycles))
        if matrix_game:
            rows.append(_row(MATRIX_GAME_ID, "matrix_game", "", matrix_game_v0.parallel_env(), 1))
    return rows


def markdown_table(rows: Sequence[tuple[str, ...]]) -> str:
    """The rows as the Markdown table of docs/envs.md."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for tid, scenario, conf, *rest in rows:
        conf = f"`{conf}`" if conf else ""
        lines.append("| " + " | ".join([f"`{tid}`", scenario, conf, *rest]) + " |")
    return "\n".join(lines)


def text_table(rows: Sequence[tuple[str, ...]]) -> str:
    """The rows as aligned plain text (sizes separated by ``/``)."""
    header = ("task id", "agents", "obs sizes", "action sizes", "state", "episode")
    body = [(r[0], r[3], r[4], r[5], r[6], r[7]) for r in rows]
    widths = [max(len(x[i]) for x in (header, *body)) for i in range(len(header))]
    return "\n".join(
        "  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip()
        for line in (header, *body)
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="mamujoco-pz",
        description="List every registered mamujoco_pz task: its agents, the observation and "
        "action size of each agent (agent_obsk=1), the state size and the episode length. "
        'Build one with pettingzoo.make("parallel", TASK_ID) after `import mamujoco_pz`, or '
        "mamujoco_pz.parallel_env(SCENARIO, AGENT_CONF).",
    )
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    parser.add_argument("--ids", action="store_true", help="print only the task ids, one a line")
    args = parser.parse_args(argv)
    if args.ids:
        from mamujoco_pz import REGISTERED_IDS

        print("\n".join(REGISTERED_IDS))
        return 0
    rows = task_rows()
    print(markdown_table(rows) if args.markdown else text_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
