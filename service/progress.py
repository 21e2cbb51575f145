"""The phases a job goes through, and how a task reports them.

A task function gets ``progress(fraction, stage, phase="")`` (see
:class:`service.execution.contract.ThrottledProgress`): ``fraction`` is the
whole task's, from 0 to 1, never going back; ``stage`` says in words what it
does; ``phase`` is one of the names below (``""`` keeps the phase it is in).
``GET /v1/jobs/{id}`` shows ``progress: {phase, fraction}``. Before a task
names a phase, a job is ``queued`` and then ``started`` (the execution
backends set those).

Standard library only: every layer may import it.
"""

from __future__ import annotations

from collections.abc import Callable

#: Reading the input: the upload, its import, the stored model.
PHASE_READ = "read"
#: Triangulating for a mesh format.
PHASE_MESH = "mesh"
#: Writing the output format and storing it.
PHASE_WRITE = "write"
#: The OpenCascade cross-check of kernel geometry.
PHASE_VERIFY = "verify"

#: A conversion's phases in order (a B-rep or model target has no mesh phase).
CONVERSION_PHASES = (PHASE_READ, PHASE_MESH, PHASE_WRITE)

#: ``progress(fraction, stage="", phase="")``.
Progress = Callable[..., None]
