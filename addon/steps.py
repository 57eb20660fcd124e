"""Jobs as generators of heavy steps: a job reads and writes Blender data
itself, and yields the part that touches none (NumPy work on arrays already
read) as a :class:`Heavy` step, whose result is sent back into it.

:func:`run_inline` drives such a generator in the calling thread; the Shade
button's ``shade.ShadeJob`` runs each step in a worker thread instead.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Heavy:
    """A step that touches no Blender data: ``fn()`` may run in another thread."""

    fn: object


def run_inline(steps):
    """Drive a generator of :class:`Heavy` steps here, in this thread; returns
    its return value. An exception from a step is raised inside the
    generator, where the step was yielded."""
    try:
        request = next(steps)
        while True:
            try:
                value = request.fn()
            except BaseException as exc:  # noqa: B036 (handed back to the generator, which decides)
                request = steps.throw(exc)
            else:
                request = steps.send(value)
    except StopIteration as stop:
        return stop.value
