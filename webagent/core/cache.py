"""A small LRU cache keyed by object identity, for values derived from frozen objects (an Observation's Scene or
features): hashing an Observation would hash every element, while ``id`` is free."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Generic, TypeVar

K = TypeVar("K")
V = TypeVar("V")


class IdentityCache(Generic[K, V]):
    """``cache.get(key, make)``: ``make(key)`` once per key object, kept for the ``maxsize`` most recently used
    (all, when None). Each entry holds its key, so the key's id cannot be reused by another object while the
    entry lives."""

    def __init__(self, maxsize: int | None) -> None:
        self.maxsize = maxsize
        self._entries: OrderedDict[int, tuple[K, V]] = OrderedDict()

    def get(self, key: K, make: Callable[[K], V]) -> V:
        hit = self._entries.get(id(key))
        if hit is not None and hit[0] is key:
            self._entries.move_to_end(id(key))
            return hit[1]
        value = make(key)
        self._entries[id(key)] = (key, value)
        if self.maxsize is not None and len(self._entries) > self.maxsize:
            self._entries.popitem(last=False)
        return value

    def discard(self, key: K) -> None:
        """Forget ``key``'s value (nothing if it has none)."""
        hit = self._entries.get(id(key))
        if hit is not None and hit[0] is key:
            del self._entries[id(key)]

    def __len__(self) -> int:
        return len(self._entries)
