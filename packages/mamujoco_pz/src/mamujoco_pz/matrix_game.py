"""The continuous matrix game (FACMAC) as a PettingZoo ``ParallelEnv``.

See :class:`MatrixGameEnv` for the full documentation and
:func:`matrix_game_reward` for the vectorised reward formula.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from numpy.typing import ArrayLike, NDArray
from pettingzoo import ParallelEnv

from mamujoco_pz.agent_spaces import AgentSpaces

__all__ = ["DEFAULT_STRIP_WIDTHS", "VARIANTS", "MatrixGameEnv", "matrix_game_reward"]

Variant = Literal["published", "paper"]

#: The supported reward variants, in documentation order.
VARIANTS: tuple[str, ...] = ("published", "paper")

#: The strip width used when ``strip_width=None`` ("variant default").
DEFAULT_STRIP_WIDTHS: dict[str, float] = {"published": 0.01, "paper": 0.1}

#: The value of every entry of every observation (and of the state).
OBSERVATION_VALUE: float = 1.0

# Epsilon of the "1e-5 / (|x - y| + 1e-5)" peak, in both variants.
_EPS = 1e-5
# Weight of the quadratic penalty -0.1 * (x**2 + y**2), in both variants.
_PENALTY_WEIGHT = 0.1
# Floor of the strip bonus in the published variant: max(0.1, ...).
_PUBLISHED_BONUS_FLOOR = 0.1


def _resolve_strip_width(variant: str, strip_width: float | None) -> float:
    """Validate ``variant`` / ``strip_width`` and return the strip width to use."""
    if not isinstance(variant, str) or variant not in VARIANTS:
        raise ValueError(
            f"unknown variant {variant!r}; allowed variants are "
            f"{', '.join(repr(v) for v in VARIANTS)}"
        )
    if strip_width is None:
        return DEFAULT_STRIP_WIDTHS[variant]
    if isinstance(strip_width, bool) or not isinstance(strip_width, numbers.Real):
        raise ValueError(
            f"strip_width must be a positive finite real number or None "
            f"(variant default), got {strip_width!r} of type "
            f"{type(strip_width).__name__}"
        )
    width = float(strip_width)
    if not math.isfinite(width) or width <= 0.0:
        raise ValueError(
            f"strip_width must be a positive finite real number or None "
            f"(variant default), got {strip_width!r}"
        )
    return width


def _reward_parts(
    x: ArrayLike, y: ArrayLike, variant: str, strip_width: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Return ``(penalty, strip_bonus, on_strip)`` arrays (broadcast of x, y).

    ``variant`` and ``strip_width`` must already be validated.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    penalty = -_PENALTY_WEIGHT * (x**2 + y**2)
    gap = np.abs(x - y)
    peak = _EPS / (gap + _EPS)  # gap >= 0, so this never divides by zero
    if variant == "published":
        on_strip = (x > 0.0) & (y > 0.0) & (gap < strip_width)
        bonus = np.maximum(_PUBLISHED_BONUS_FLOOR, peak) + x + y
    else:  # "paper"
        on_strip = gap < strip_width
        bonus = peak
    strip = np.where(on_strip, bonus, 0.0)
    penalty, strip, on_strip = np.broadcast_arrays(penalty, strip, on_strip)
    return penalty, strip, on_strip


def matrix_game_reward(
    x: ArrayLike,
    y: ArrayLike,
    variant: Variant = "published",
    strip_width: float | None = None,
) -> NDArray[np.float64] | float:
    """The continuous matrix game reward, vectorised over numpy arrays.

    Args:
        x: action(s) of ``agent_0``; any array-like, broadcast against ``y``.
        y: action(s) of ``agent_1``.
        variant: ``"published"`` (FACMAC ``cts_matrix_game`` code, the default)
            or ``"paper"`` (eq. 23 of the FACMAC paper as printed). See
            :class:`MatrixGameEnv` for the formulas.
        strip_width: width of the rewarding strip around the diagonal ``x == y``;
            ``None`` means the variant default (0.01 published, 0.1 paper).

    Returns:
        The reward as a python ``float`` if both inputs are scalars, otherwise
        a float64 array of the broadcast shape.

    The inputs are used as given: unlike :meth:`MatrixGameEnv.step`, this
    function does **not** clip them to ``[-1, 1]``.

    Raises:
        ValueError: unknown ``variant``, or ``strip_width`` not positive and finite.
        ValueError: ``strip_width`` is not a real number (or is a bool).
    """
    width = _resolve_strip_width(variant, strip_width)
    penalty, strip, _ = _reward_parts(x, y, variant, width)
    reward = penalty + strip
    if reward.ndim == 0:
        return float(reward)
    return reward


class MatrixGameEnv(AgentSpaces, ParallelEnv[str, np.ndarray, np.ndarray], EzPickle):
    """## Description

    The continuous (cooperative) matrix game from FACMAC (Peng et al., 2021,
    "FACMAC: Factored Multi-Agent Centralised Policy Gradients"), a one-step,
    two-agent, fully cooperative game with a thin rewarding strip along the
    diagonal ``x == y``. It tests whether a method can coordinate on a narrow
    joint optimum instead of settling for a broad decoy.

    Two agents, ``agent_0`` and ``agent_1``, each choose one real number: ``x``
    (``agent_0``) and ``y`` (``agent_1``). Both receive the same reward and the
    episode ends after that single step.

    ## Action Space

    Each agent's action space is ``Box(-1.0, 1.0, (1,), float32)``.

    | Agent     | Action | Min  | Max |
    |-----------|--------|------|-----|
    | `agent_0` | `x`    | -1.0 | 1.0 |
    | `agent_1` | `y`    | -1.0 | 1.0 |

    `step` accepts, per agent, an array-like of shape `(1,)` or a scalar /
    shape `()`, of integer or floating dtype. Finite out-of-range values are
    **clipped** to `[-1, 1]` before the reward is computed (so `(5, 5)` scores
    exactly like `(1, 1)`). A missing or unknown agent, any other shape, a
    non-numeric (including boolean or complex) dtype, or a NaN / infinite value
    raises `ValueError` naming the agent; so does stepping an episode that has
    ended (call `reset()`). `actions` that is not a dict raises `ValueError`.

    ## Observation Space

    Each agent's observation space is ``Box(0.0, 1.0, (1,), float32)``. The game
    is stateless, so the observation is the **constant** ``[1.0]`` for every
    agent, at reset and after the step (a constant 1 rather than 0 so that
    networks with a bias-free first layer still get a non-zero input).

    `state()` returns the concatenation of both agents' observations, the
    constant ``[1.0, 1.0]``, and `state_space` is
    ``Box(0.0, 1.0, (2,), float32)``.

    ## Rewards

    The reward is shared: both agents get the same python `float`. Actions are
    clipped to `[-1, 1]` first. With `w = strip_width`:

    **`variant="published"`** (default; the FACMAC `cts_matrix_game` code,
    default `w = 0.01`):

        r = -0.1 * (x**2 + y**2)
            + [max(0.1, 1e-5 / (|x - y| + 1e-5)) + x + y   if x > 0 and y > 0 and |x - y| < w
               0                                           otherwise]

    The optimum is `r = 2.8` at `(1, 1)`
    (`-0.2 + max(0.1, 1) + 2`). Off the strip only the penalty is paid, so the
    best off-strip reward is `0` at `(0, 0)` (which is *not* on the strip,
    since it needs `x > 0` and `y > 0`): that is the decoy a poorly
    coordinating learner converges to.

    **`variant="paper"`** (eq. 23 of the FACMAC paper exactly as printed,
    default `w = 0.1`):

        r = -0.1 * (x**2 + y**2) + [1e-5 / (1e-5 + |x - y|)   if |x - y| < w
                                    0                         otherwise]

    Under this formula the optimum is at `(0, 0)` with `r = 1`, and the far
    corner `(1, 1)` only gets `0.8`. The paper's text (which describes the
    optimum as the far corner of the strip) contradicts its own printed
    formula; this variant is provided to reproduce the formula as printed,
    and the published code's formula is the default.

    `matrix_game_reward(x, y, variant, strip_width)` is the same formula as a
    vectorised pure function (it does not clip). The per-agent `infos` split
    the reward into `"reward_penalty"` (the quadratic term) and
    `"reward_strip"` (the strip term), and give `"on_strip"` (whether the
    strip term applied); at reset they are `0.0`, `0.0` and `False`, so reset
    and step infos have identical keys.

    ## Episode End

    Every episode lasts exactly one step: after it, `terminations` is `True`
    and `truncations` is `False` for both agents, and `agents` becomes `[]`.

    ## Arguments

    | Argument      | Default       | Description |
    |---------------|---------------|-------------|
    | `variant`     | `"published"` | `"published"` (FACMAC code) or `"paper"` (eq. 23 as printed). |
    | `strip_width` | `None`        | Strip half-width `w` in `|x - y| < w`; positive and finite. `None`: variant default (0.01 published, 0.1 paper). |
    | `render_mode` | `None`        | Only `None` is supported (nothing to render). |

    An unknown `variant`, a non-positive or non-finite `strip_width`, or a
    `render_mode` other than `None` raises `ValueError` (a non-numeric
    `strip_width` raises `ValueError`).

    The environment is deterministic; the `seed` of `reset` is accepted and
    ignored. Instances are picklable (via `EzPickle`: unpickling rebuilds the
    environment from its constructor arguments, so call `reset()` after).

    ## Version History

    * v0: Initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "matrix_game_v0",
        "render_modes": [],
        "is_parallelizable": True,
        "render_fps": 1,
    }

    def __init__(
        self,
        *,
        variant: Variant = "published",
        strip_width: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        EzPickle.__init__(self, variant=variant, strip_width=strip_width, render_mode=render_mode)
        self.strip_width: float = _resolve_strip_width(variant, strip_width)
        self.variant: str = variant
        if render_mode is not None:
            raise ValueError(
                f"unsupported render_mode {render_mode!r}; this environment has "
                "nothing to render, only render_mode=None is supported"
            )
        self.render_mode: str | None = render_mode

        self.possible_agents: list[str] = ["agent_0", "agent_1"]
        self.agents: list[str] = []
        self.observation_spaces: dict[str, spaces.Box] = {
            agent: spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
            for agent in self.possible_agents
        }
        self.action_spaces: dict[str, spaces.Box] = {
            agent: spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
            for agent in self.possible_agents
        }
        self.state_space: spaces.Box = spaces.Box(
            0.0, 1.0, shape=(len(self.possible_agents),), dtype=np.float32
        )

    # ------------------------------------------------------------- observations
    def _observations(self) -> dict[str, np.ndarray]:
        return {
            agent: np.full((1,), OBSERVATION_VALUE, dtype=np.float32)
            for agent in self.possible_agents
        }

    def state(self) -> np.ndarray:
        """The global state: both observations concatenated, ``[1.0, 1.0]``."""
        return np.full(self.state_space.shape, OBSERVATION_VALUE, dtype=self.state_space.dtype)

    # ------------------------------------------------------------------ episode
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start a new one-step episode; ``seed`` and ``options`` are ignored."""
        self.agents = self.possible_agents[:]
        infos = {
            agent: {"reward_penalty": 0.0, "reward_strip": 0.0, "on_strip": False}
            for agent in self.agents
        }
        return self._observations(), infos

    def _validated_action(self, agent: str, action: Any) -> float:
        """Check one agent's action and return it as a clipped python float."""
        allowed = (
            "expected a finite int or float scalar, or an array-like of shape (1,), "
            "within the action space Box(-1.0, 1.0, (1,), float32) "
            "(finite out-of-range values are clipped)"
        )
        try:
            arr = np.asarray(action)
        except Exception as err:  # e.g. ragged nested sequences
            raise ValueError(
                f"action for agent {agent!r} could not be converted to an array ({err}); {allowed}"
            ) from err
        if arr.dtype.kind not in "iuf":
            raise ValueError(
                f"action for agent {agent!r} has non-numeric dtype {arr.dtype} "
                f"(value {action!r}); {allowed}"
            )
        if arr.shape not in ((), (1,)):
            raise ValueError(f"action for agent {agent!r} has shape {arr.shape}; {allowed}")
        value = float(arr.reshape(()))
        if not math.isfinite(value):
            raise ValueError(f"action for agent {agent!r} is not finite ({value}); {allowed}")
        return min(1.0, max(-1.0, value))

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Play the single step of the game with ``{agent: action}``.

        Returns ``(observations, rewards, terminations, truncations, infos)``,
        each keyed by both agents; afterwards ``agents`` is ``[]``.
        """
        if not self.agents:
            raise ValueError(
                "step() called on an environment with no live agents: the "
                "one-step episode has ended (or reset() was never called); "
                "call reset() to start a new episode"
            )
        if not isinstance(actions, Mapping):
            raise ValueError(
                f"actions must be a dict mapping agent names to actions, got "
                f"{type(actions).__name__}"
            )
        unknown = [agent for agent in actions if agent not in self.agents]
        if unknown:
            raise ValueError(
                f"actions given for unknown agent(s) {unknown}; the live agents are {self.agents}"
            )
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ValueError(
                f"missing action for agent(s) {missing}; step() needs one action "
                f"for every live agent: {self.agents}"
            )
        x = self._validated_action("agent_0", actions["agent_0"])
        y = self._validated_action("agent_1", actions["agent_1"])

        parts = _reward_parts(x, y, self.variant, self.strip_width)
        penalty, strip, on_strip = float(parts[0]), float(parts[1]), bool(parts[2])
        reward = penalty + strip

        agents = self.agents
        self.agents = []
        rewards = dict.fromkeys(agents, reward)
        terminations = dict.fromkeys(agents, True)
        truncations = dict.fromkeys(agents, False)
        infos = {
            agent: {
                "reward_penalty": penalty,
                "reward_strip": strip,
                "on_strip": on_strip,
            }
            for agent in agents
        }
        return self._observations(), rewards, terminations, truncations, infos

    def render(self) -> None:
        """Nothing to render (only ``render_mode=None`` is supported)."""

    def close(self) -> None:
        """Nothing to release."""
