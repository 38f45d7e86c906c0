"""Which steps of a formation view can be drawn, from keyed values that arrive out of order.

The formation view draws step k once it holds every key's value of step k (each UAV's
position and desired position, the leader's reference), or knows the key has none for
it: the key's node was dropped (lockstep), is silent now (realtime: `stale_steps` behind
the newest step heard), or skipped k and was heard again later (a respawned or paused
UAV: one key's values arrive in order, so a later one means k's will never come). Such a
key is drawn where it was last seen before k. Pure Python: the view node is a thin adapter.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Hashable, Iterable
from typing import Any


class StepAssembler:
    """Collect values per step and key; `add` returns the steps that became whole."""

    def __init__(self, keys: Iterable[Hashable], every: int = 1, stale_steps: int | None = None):
        self._needed = frozenset(keys)
        self._every = every  # steps between a key's values
        self._stale_steps = stale_steps  # None: a key is only absent once dropped
        self._pending: dict[int, dict[Hashable, Any]] = defaultdict(dict)
        self._last: dict[Hashable, tuple[int, Any]] = {}  # key -> (newest step, its value)
        self._gaps: dict[Hashable, list[tuple[int, int, Any]]] = defaultdict(list)  # (after, before, value)
        self._dropped: set[Hashable] = set()
        self._newest = -1
        self._drawn: set[int] = set()  # a late value of a drawn step (a resumed UAV's backlog) starts no new one
        # the stale keys, made once per (newest step, drops): a key leaves them only when heard again
        self._stale_cache: tuple[tuple[int, int], set[Hashable]] | None = None

    @property
    def pending(self) -> int:
        """Steps heard of but not yet whole."""
        return len(self._pending)

    def add(self, key: Hashable, step: int, value: Any) -> list[tuple[int, dict[Hashable, Any]]]:
        """Record `key`'s value of `step`; return (step, value of every key) of each step that is now whole."""
        last = self._last.get(key)
        if last is not None and step - last[0] > self._every:
            self._gaps[key].append((last[0], step, last[1]))  # it skipped the steps in between
        if last is None or step >= last[0]:
            self._last[key] = (step, value)
            if self._stale_cache is not None and key in self._stale_cache[1]:
                self._stale_cache = None  # heard again: maybe no longer stale
        self._newest = max(self._newest, step)
        if step not in self._drawn:
            self._pending[step][key] = value
        return self._ready(upto=step)  # also when drawn: its gap or freshness may complete another step

    def drop(self, keys: Iterable[Hashable]) -> list[tuple[int, dict[Hashable, Any]]]:
        """These keys' nodes left the mission: draw them where they were last seen from now on."""
        self._dropped |= set(keys)
        return self._ready(upto=None)

    def _ready(self, upto: int | None) -> list[tuple[int, dict[Hashable, Any]]]:
        stale = None  # made only for a step that lacks a key (most adds complete none or all)
        done = []
        for k in sorted(s for s in self._pending if upto is None or s <= upto):
            got = self._pending[k]
            missing = len(self._needed) - len(got)
            if not missing:
                done.append((k, self._pending.pop(k)))
                continue
            if stale is None:
                stale = self._stale_keys()
            if missing > len(stale) + len(self._gaps):
                continue  # more keys lack a value than could be filled: the step's values are still coming
            filled = {}
            for key in self._needed - got.keys():
                value = self._absent_value(key, k, stale)
                if value is _MISSING:
                    break
                filled[key] = value
            else:
                done.append((k, {**filled, **self._pending.pop(k)}))
        if self._gaps:  # a gap that ends before every step still to draw fills none of them any more
            first = min((self._next_possible_step(), *self._pending))  # the former is <= newest + 1
            for key in list(self._gaps):
                self._gaps[key] = [g for g in self._gaps[key] if g[1] > first]
                if not self._gaps[key]:
                    del self._gaps[key]
        self._drawn.update(k for k, _ in done)
        return done

    def _next_possible_step(self) -> int:
        """The oldest step that can still become pending: each key's values arrive in order, so
        every key adds only steps after its newest, but other keys' values of earlier steps can
        still be on their way (a respawned UAV's first value may overtake them)."""
        lasts = [self._last.get(key) for key in self._needed]
        if None in lasts:
            return -1  # a key never heard can bring any step
        return min(k for k, _ in lasts) + 1

    def _stale_keys(self) -> set[Hashable]:
        if self._stale_steps is None:
            return self._dropped
        version = (self._newest, len(self._dropped))  # drops only grow
        if self._stale_cache is None or self._stale_cache[0] != version:
            silent = {key for key, (k, _) in self._last.items() if self._newest - k > self._stale_steps}
            self._stale_cache = (version, self._dropped | silent)
        return self._stale_cache[1]

    def _absent_value(self, key: Hashable, step: int, stale: set[Hashable]) -> Any:
        """The value to draw for a key that has none at `step`, or _MISSING to wait for it."""
        for after, before, value in self._gaps.get(key, ()):
            if after < step < before:
                return value
        if key in stale and key in self._last:
            return self._last[key][1]
        return _MISSING


_MISSING = object()
