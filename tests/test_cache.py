"""IdentityCache: one value per key object, most recently used kept, never a stale hit through a reused id."""

from webagent.core.cache import IdentityCache
from webagent.core import Goal, Observation


def test_a_key_object_is_made_once_and_equal_objects_are_separate_keys() -> None:
    made: list[Observation] = []
    cache: IdentityCache[Observation, int] = IdentityCache(maxsize=4)

    def make(obs: Observation) -> int:
        made.append(obs)
        return len(made)

    a = Observation(goal=Goal(utterance="x"))
    b = Observation(goal=Goal(utterance="x"))  # equal to a, another object
    assert cache.get(a, make) == 1 and cache.get(a, make) == 1
    assert cache.get(b, make) == 2
    assert made == [a, b] and made[0] is a and made[1] is b


def test_the_least_recently_used_entry_goes_first() -> None:
    cache: IdentityCache[object, int] = IdentityCache(maxsize=2)
    keys = [object(), object(), object()]
    calls: list[int] = []
    for i, key in enumerate(keys[:2]):
        cache.get(key, lambda _k, i=i: calls.append(i) or i)
    cache.get(keys[0], lambda _k: calls.append(99) or 99)  # a hit: keys[0] is now the most recent
    cache.get(keys[2], lambda _k: calls.append(2) or 2)  # evicts keys[1]
    assert len(cache) == 2 and calls == [0, 1, 2]
    assert cache.get(keys[1], lambda _k: calls.append(11) or 11) == 11  # made again
    assert cache.get(keys[2], lambda _k: -1) == 2
