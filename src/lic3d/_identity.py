"""Identity of the data objects the renderer caches GPU resources for."""

from __future__ import annotations

import itertools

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
        self.__dict__.update(state)
        self._new_uid()
