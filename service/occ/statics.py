"""OpenCascade's process-global settings (``Interface_Static``) changed under one lock.

``Interface_Static`` holds the STEP schema, the output length unit, the IGES
mode and the like for the whole process, so two threads exporting at once
could mix them. Every change goes through :func:`configured`, which holds one
lock for the whole export: it creates a writer first (measured here: until a
writer has been created, ``SetIVal`` / ``SetCVal`` return False and change
nothing), sets the values, then creates the writer the caller uses (the IGES
writer reads its unit when it is constructed; the STEP writer's model is
rebuilt with ``Model(True)`` by the caller), lets the caller transfer and
write, and restores the previous values before releasing the lock.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TypeVar

from OCP.Interface import Interface_Static

T = TypeVar("T")

#: Held for the whole create-set-transfer-write-restore sequence of an export.
STATICS_LOCK = threading.RLock()


@contextmanager
def configured(
    factory: Callable[[], T],
    integers: Mapping[str, int] | None = None,
    strings: Mapping[str, str] | None = None,
) -> Iterator[T]:
    """Create an OpenCascade object with ``factory`` and set statics around its use.

    Parameters
    ----------
    factory : callable
        Creates the writer. It is called twice: once to register the
        writer's statics, and again, after they are set, for the writer
        that is yielded.
    integers, strings : mapping of static name to value
        Set with ``Interface_Static.SetIVal`` / ``SetCVal`` after the writer exists.

    Yields
    ------
    The object ``factory`` made. The lock is held until the ``with`` block ends,
    and the statics are restored to their previous values on the way out.

    Raises
    ------
    RuntimeError
        When OpenCascade refuses a value (a programming error: options are
        validated before they get here).
    """
    integers = dict(integers or {})
    strings = dict(strings or {})
    with STATICS_LOCK:
        factory()
        saved_integers = {name: Interface_Static.IVal_s(name) for name in integers}
        saved_strings = {name: Interface_Static.CVal_s(name) for name in strings}
        try:
            for name, value in integers.items():
                if not Interface_Static.SetIVal_s(name, int(value)):
                    raise RuntimeError(f"OpenCascade refused {name} = {value!r}")
            for name, text in strings.items():
                if not Interface_Static.SetCVal_s(name, str(text)):
                    raise RuntimeError(f"OpenCascade refused {name} = {text!r}")
            yield factory()
        finally:
            for name, value in saved_integers.items():
                Interface_Static.SetIVal_s(name, value)
            for name, text in saved_strings.items():
                Interface_Static.SetCVal_s(name, text)


def current(name: str) -> str:
    """The current value of a static as text (for tests and reports)."""
    with STATICS_LOCK:
        return str(Interface_Static.CVal_s(name))
