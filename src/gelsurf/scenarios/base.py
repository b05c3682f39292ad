"""What every scenario of ``gelsurf run SCENARIO`` is: a name, a configuration schema and a
``run`` that writes its results into a result folder (:mod:`gelsurf.runner` runs it)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

if TYPE_CHECKING:
    from ..config import Schema
    from ..output import ResultDir
    from ..runner import RunOptions


class Scenario(ABC):
    """The shared header of a scenario.

    Attributes
    ----------
    name : str
        The name ``gelsurf run NAME`` takes.
    schema : Schema
        Its configuration keys (``gelsurf run NAME --help-config`` lists them).
    resumable : bool
        Whether it writes checkpoints through ``out.checkpoints`` (:mod:`gelsurf.checkpoint`),
        so that an interrupted run can be resumed.
    default_sweep : tuple or None
        (KEY, values): the sweep run without ``--sweep``, or None.
    combine : callable or None
        ``combine(runs, out)`` of a sweep: writes the sweep's own files into ``out`` and returns
        the items its summary.json adds (see :func:`gelsurf.runner.sweep`), or None.
    """

    name: ClassVar[str]
    schema: ClassVar[Schema]
    resumable: ClassVar[bool] = False
    default_sweep: ClassVar[tuple | None] = None
    combine = None

    @abstractmethod
    def run(self, cfg: dict, out: ResultDir, options: RunOptions) -> dict:
        """Run the scenario and return its summary.

        Parameters
        ----------
        cfg : dict
            The parsed configuration (:meth:`Schema.parse`).
        out : ResultDir
            The result folder its files go into.
        options : RunOptions
            How it is run: its ``mesh`` level, and the ``solver``, ``native_code`` and
            ``threads`` that its problems and their time stepping take.
        """
