"""Identity of the data objects the renderer caches GPU resources for."""

from __future__ import annotations

import itertools

import numpy as np

_counter = itertools.count(1)


class Identified:
    """Gives an object a ``uid`` unique in this process (the renderer's cache key).

    A copied or unpickled object gets a new one: the uid it carried may belong to another
    object here (another process counts from 1 too), which would serve it a stale texture.
    """

    uid: int

    def _new_uid(self) -> None:
        object.__setattr__(self, "uid", next(_counter))

    def __setstate__(self, state: dict) -> None:
        # arrays come back writable from pickle and deepcopy: freeze them again
        self.__dict__.update({k: _refrozen(v) for k, v in state.items()})
        self._new_uid()


def frozen_array(value, dtype=None, *, copy: bool = True) -> np.ndarray:
    """A read-only copy of ``value``, as a view whose base is read-only too, so that not even
    ``flags.writeable = True`` makes it writable again (a data object's arrays are cache keys
    and cache entries). ``copy=False`` freezes an array nobody else holds in place."""
    owner = np.array(value, dtype=dtype, copy=True) if copy else np.asarray(value, dtype=dtype)
    owner.flags.writeable = False
    view = owner.view()
    view.flags.writeable = False
    return view


def _refrozen(value):
    if isinstance(value, np.ndarray) and value.flags.writeable:
        return frozen_array(value)
    return value


class FrozenDict(dict):
    """A dict that refuses changes (``TypeError``), for the parameters of a data object; it
    compares by content and pickles as a FrozenDict."""

    def _refuse(self, *args, **kwargs):
        raise TypeError(f"{type(self).__name__} is read-only")

    __setitem__ = __delitem__ = __ior__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):
        return (type(self), (dict(self),))

    def __copy__(self) -> FrozenDict:
        return self

    def __deepcopy__(self, memo) -> FrozenDict:
        import copy

        return type(self)(copy.deepcopy(dict(self), memo))
