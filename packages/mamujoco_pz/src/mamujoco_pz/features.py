"""The per-step feature vector and the compiled gathers that build observations from it.

Every step, the simulator exposes a handful of *channels* for the whole batch, each a
``[num_envs, size]`` array: raw MuJoCo quantities (``qpos``, ``qvel``, ``cfrc_ext`` ...), clipped
variants the reference observes (``qvel_clip10``, ``cfrc_ext_clip1``), and robot-specific derived
channels (e.g. Reacher's fingertip-to-target vector). The channels a task needs are concatenated
into one feature vector ``F[num_envs, F_dim]``; each agent's observation and the global state are
then ``F[:, index_array]``, with index arrays compiled once from :data:`~mamujoco_pz.graph.Ref`
lists.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from mamujoco_pz.graph import Ref

Channels = Mapping[str, np.ndarray]
DerivedFn = Callable[[Callable[[str], np.ndarray]], np.ndarray]
"""A derived channel: given a getter for other channels, returns a ``[num_envs, size]`` array."""

# MjData fields read directly, flattened per copy, and how many scalars they hold.
RAW_SIZES: dict[str, Callable[[mujoco.MjModel], int]] = {
    "qpos": lambda m: m.nq,
    "qvel": lambda m: m.nv,
    "qfrc_actuator": lambda m: m.nv,
    "ctrl": lambda m: m.nu,
    "cinert": lambda m: m.nbody * 10,
    "cvel": lambda m: m.nbody * 6,
    "cfrc_ext": lambda m: m.nbody * 6,
    "xpos": lambda m: m.nbody * 3,
    "xipos": lambda m: m.nbody * 3,
    "ten_length": lambda m: m.ntendon,
    "ten_velocity": lambda m: m.ntendon,
}

RNE_FIELDS = frozenset({"cfrc_ext"})
"""Fields only valid after ``mj_rnePostConstraint`` (Gymnasium calls it after every step)."""


def _clip(source: str, bound: float) -> tuple[str, DerivedFn]:
    # np.clip's values (NaN included) without its Python-level dispatch.
    return source, lambda get: np.minimum(np.maximum(get(source), -bound), bound)


CLIPPED: dict[str, tuple[str, float]] = {
    "qvel_clip10": ("qvel", 10.0),
    "cfrc_ext_clip1": ("cfrc_ext", 1.0),
    "cinert_clip1": ("cinert", 1.0),
    "cvel_clip1": ("cvel", 1.0),
}
"""The clipped channels: name -> (raw field, bound); the values are the field's in [-bound, bound]."""

# Derived channels every robot may use: name -> (the raw field it reads, function).
COMMON_DERIVED: dict[str, tuple[str, DerivedFn]] = {
    **{name: _clip(src, bound) for name, (src, bound) in CLIPPED.items()},
    "qpos_sin": ("qpos", lambda get: np.sin(get("qpos"))),
    "qpos_cos": ("qpos", lambda get: np.cos(get("qpos"))),
}


@dataclass(frozen=True)
class DerivedChannel:
    """A robot-specific channel computed from raw fields.

    Attributes:
        size: Number of scalars per copy.
        reads: The raw MjData fields it needs (so the simulator knows, e.g., to run
            ``mj_rnePostConstraint``).
        fn: ``fn(get) -> [num_envs, size]``, ``get(name)`` returning a raw field's batch array.
        clip: ``(field, low, high)`` when ``fn`` is ``np.minimum(np.maximum(field, low), high)``:
            a step then computes it once with any channel of the same clip (Ant's v5
            contact-force channel is ``cfrc_ext_clip1`` at the default range).
    """

    size: int
    reads: tuple[str, ...]
    fn: DerivedFn
    clip: tuple[str, float, float] | None = None


class FeatureLayout:
    """Compiles reference lists into index arrays over one concatenated feature vector.

    Args:
        model: The MuJoCo model (for channel sizes).
        ref_lists: Every reference list that will be gathered (agent observations, state).
        derived: Robot-specific derived channels.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ref_lists: Sequence[Sequence[Ref]],
        derived: Mapping[str, DerivedChannel] | None = None,
    ) -> None:
        derived = dict(derived or {})
        sizes: dict[str, int] = {name: fn(model) for name, fn in RAW_SIZES.items()}
        self._derived_fns: dict[str, DerivedFn] = {}
        reads: dict[str, tuple[str, ...]] = {}
        # Channels that are the same clip of the same field (computed once per step).
        clips: dict[str, tuple[str, float, float]] = {
            name: (src, -bound, bound) for name, (src, bound) in CLIPPED.items()
        }
        for name, (src, fn) in COMMON_DERIVED.items():
            sizes[name] = sizes[src]
            self._derived_fns[name] = fn
            reads[name] = (src,)
        for name, ch in derived.items():
            sizes[name] = ch.size
            self._derived_fns[name] = ch.fn
            reads[name] = ch.reads
            if ch.clip is not None:
                clips[name] = ch.clip
            else:
                clips.pop(name, None)

        used = sorted({ch for refs in ref_lists for ch, _ in refs})
        unknown = [ch for ch in used if ch not in sizes]
        if unknown:
            raise ValueError(f"unknown observation channel(s) {unknown}; known: {sorted(sizes)}")
        self.channels: tuple[str, ...] = tuple(used)
        self.raw_fields: frozenset[str] = frozenset(
            f for ch in used for f in (reads.get(ch, (ch,)))
        )
        offsets: dict[str, int] = {}
        total = 0
        for ch in self.channels:
            offsets[ch] = total
            total += sizes[ch]
        self.size = total
        self._offsets = offsets
        self._sizes = sizes
        first: dict[tuple[str, str, str], str] = {}
        self._same_as: dict[str, str] = {}
        """channel -> an earlier channel of the same clip"""
        for ch in self.channels:
            if ch in clips:
                src, low, high = clips[ch]
                # By repr, so that bounds 0.0 and -0.0 (different results) stay apart.
                key = (src, repr(float(low)), repr(float(high)))
                self._same_as[ch] = first.setdefault(key, ch)

    def index(self, refs: Sequence[Ref]) -> np.ndarray:
        """The flat index array of a reference list into the feature vector."""
        out = np.empty(len(refs), dtype=np.intp)
        for i, (ch, idx) in enumerate(refs):
            size = self._sizes[ch]
            if not -size <= idx < size:
                raise ValueError(f"index {idx} out of range for channel {ch!r} of size {size}")
            out[i] = self._offsets[ch] + idx % size
        return out

    def ref(self, i: int) -> Ref:
        """The reference ``(channel, index)`` of entry ``i`` of the feature vector (the inverse
        of :meth:`index`, for messages)."""
        if not 0 <= i < self.size:
            raise ValueError(f"feature index {i} out of range for a layout of size {self.size}")
        for ch in reversed(self.channels):
            if i >= self._offsets[ch]:
                return ch, int(i - self._offsets[ch])
        raise AssertionError("unreachable")  # pragma: no cover

    def canonical(self) -> np.ndarray:
        """``out[f]``: the first feature index whose channel holds the same values as ``f``'s.

        Channels are compared by evaluating them on one synthetic input spanning many scales
        (e.g. a robot's ``cfrc_ext`` clipped to its default ``contact_force_range`` of
        [-1, 1] is ``cfrc_ext_clip1``); a channel that cannot be evaluated there equals only
        itself.
        """
        rng = np.random.default_rng(0)
        probe: dict[str, np.ndarray] = {}

        def get(name: str) -> np.ndarray:
            if name not in probe:
                if name not in RAW_SIZES:
                    raise KeyError(name)
                n = self._sizes[name]
                probe[name] = rng.standard_normal((2, n)) * 10.0 ** rng.uniform(-3, 3, (2, n))
            return probe[name]

        out = np.arange(self.size, dtype=np.intp)
        seen: dict[tuple[int, bytes], str] = {}
        for ch in self.channels:
            try:
                fn = self._derived_fns.get(ch)
                values = np.asarray(get(ch) if fn is None else fn(get), dtype=np.float64)
            except Exception:  # noqa: BLE001 - a channel the probe cannot evaluate: itself only
                continue
            key = (self._sizes[ch], values.tobytes())
            first = seen.setdefault(key, ch)
            if first != ch:
                start, size = self._offsets[ch], self._sizes[ch]
                out[start : start + size] = self._offsets[first] + np.arange(size)
        return out

    def clipped_from(self) -> tuple[np.ndarray, np.ndarray]:
        """For entries of a clipped channel (:data:`CLIPPED`) whose raw field is also in the
        layout: ``(raw feature index, bound)``; other entries: ``(themselves, inf)``."""
        raw = np.arange(self.size, dtype=np.intp)
        bound = np.full(self.size, np.inf)
        for ch, (src, b) in CLIPPED.items():
            if ch in self._offsets and src in self._offsets:
                start, size = self._offsets[ch], self._sizes[ch]
                raw[start : start + size] = self._offsets[src] + np.arange(size)
                bound[start : start + size] = b
        return raw, bound

    def builder(self, raw: Callable[[str], np.ndarray], stable: bool) -> Callable[[], np.ndarray]:
        """A zero-argument :meth:`build` bound to one source of raw fields.

        Args:
            raw: ``raw(field) -> [num_envs, size]``.
            stable: ``raw`` returns the same live view on every call (one copy of MjData, or
                ``mujoco.batch``'s bound arrays), so the views can be fetched once here instead
                of on every step. The builder then fills one buffer in place and returns it
                on every call (the same values as :meth:`build`; a caller keeps what must
                outlive the next call as a copy, e.g. a gather).
        """
        if not stable:
            return lambda: self.build(raw)
        views = [None if ch in self._derived_fns else raw(ch) for ch in self.channels]
        fns = [self._derived_fns.get(ch) for ch in self.channels]
        spans = [
            slice(self._offsets[ch], self._offsets[ch] + self._sizes[ch]) for ch in self.channels
        ]
        out: np.ndarray | None = None
        if all(fn is None for fn in fns):
            pairs = list(zip(spans, views))
            out = np.empty((views[0].shape[0], self.size))

            def copy_raw() -> np.ndarray:
                for span, view in pairs:
                    out[:, span] = view
                return out

            return copy_raw
        # A channel of the same clip as an earlier one reuses its array (its position).
        position = {ch: i for i, ch in enumerate(self.channels)}
        same = [position[self._same_as.get(ch, ch)] for ch in self.channels]
        plan = [(i, v, fn, j) for i, (v, fn, j) in enumerate(zip(views, fns, same))]

        def build() -> np.ndarray:
            nonlocal out
            parts: list[np.ndarray] = []
            for i, v, fn, j in plan:
                parts.append(v if fn is None else parts[j] if j < i else fn(raw))
            if out is None:
                out = np.empty((parts[0].shape[0], self.size))
            for span, part in zip(spans, parts):
                out[:, span] = part
            return out

        return build

    def build(self, raw: Callable[[str], np.ndarray]) -> np.ndarray:
        """Concatenate the used channels into ``F[num_envs, size]``.

        Args:
            raw: ``raw(field) -> [num_envs, size]`` for a raw MjData field.
        """
        parts = []
        for ch in self.channels:
            fn = self._derived_fns.get(ch)
            parts.append(raw(ch) if fn is None else fn(raw))
        if len(parts) == 1:
            return np.array(parts[0], dtype=np.float64)
        return np.concatenate(parts, axis=1)
