"""gelsurf on several MPI ranks: ``mpiexec -n N gelsurf run ...`` (docs/mpi.md).

Serial unless started by an MPI launcher on more than one rank, and then only with
mpi4py installed (``pip install gelsurf[mpi]``).  Rank 0 makes the mesh and sends its
parts to the others (NGSolve keeps no elements on rank 0); the forms, Newton's method and
the integrals are then the serial ones, reduced over the ranks by NGSolve.  Rank 0 alone
writes the result folder and the messages; every rank writes its own part of the VTK fields.
gelsurf's own errors are raised on every rank alike (a choice made on rank 0 is shared by
:func:`on_root`, and the solver's decisions rest on reduced values), so each rank ends with
the same exit status; any other exception ends all of them (:func:`abort`).
"""

from __future__ import annotations

import functools
import os
import sys

import ngsolve
import numpy as np

from .errors import GelsurfError

# Set by the launchers: MPICH's Hydra and Slurm's PMI (PMI_SIZE), Open MPI (OMPI_*), PMIx.
_LAUNCH_SIZE = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE")
_LAUNCH_RANK = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")


def _launched_size() -> int:
    """The number of ranks an MPI launcher started (1 without one)."""
    sizes = [int(os.environ[name]) for name in _LAUNCH_SIZE if os.environ.get(name, "").isdigit()]
    return max(sizes, default=1)


@functools.cache
def world():
    """mpi4py's COMM_WORLD if this process is one of several MPI ranks, else None (also when
    mpi4py is missing: :func:`check_launch` says so)."""
    if not any(name in os.environ for name in _LAUNCH_SIZE + _LAUNCH_RANK):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        return None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


def check_launch() -> None:
    """GelsurfError if an MPI launcher started several ranks but mpi4py is missing (each
    rank would run the whole problem alone, into the same folder)."""
    if world() is None and _launched_size() > 1:
        raise GelsurfError(f"started on {_launched_size()} MPI ranks, but mpi4py is not installed: "
                           f"pip install 'gelsurf[mpi]'")


def _comm(mesh=None):
    """The mpi4py communicator of the ranks that share ``mesh`` (without a mesh: all ranks),
    or None when there is only one (NGSolve reduces a mesh's integrals over the same ranks)."""
    if mesh is None:
        return world()
    return mesh.comm.mpi4py if mesh.comm.size > 1 else None


def rank() -> int:
    comm = world()
    return 0 if comm is None else comm.rank


def ranks() -> int:
    comm = world()
    return 1 if comm is None else comm.size


def is_root() -> bool:
    """True on rank 0 (and in a serial run): the rank that writes the result folder."""
    return rank() == 0


def on_root(action):
    """``action()`` on rank 0 only, its result (or the GelsurfError it raised) shared with
    every rank: all of them return the same value or raise the same error."""
    comm = world()
    if comm is None:
        return action()
    outcome = None
    if comm.rank == 0:
        try:
            outcome = (action(), None)
        except GelsurfError as err:
            outcome = (None, err)
    value, error = comm.bcast(outcome, root=0)
    if error is not None:
        raise error
    return value


def everywhere(action, mesh=None):
    """``action()`` on every rank (of ``mesh``); if it raised a GelsurfError on any rank, the
    first such error is raised on all of them (else each rank returns its own result)."""
    comm = _comm(mesh)
    if comm is None:
        return action()
    try:
        value, error = action(), None
    except GelsurfError as err:
        value, error = None, err
    errors = [e for e in comm.allgather(error) if e is not None]
    if errors:
        raise errors[0]
    return value


def gather(value, mesh=None) -> list:
    """Every rank's (of ``mesh``) ``value``, in rank order, on every rank."""
    comm = _comm(mesh)
    return [value] if comm is None else comm.allgather(value)


def point_values(mesh, coefficients, points, vb=ngsolve.VOL, outside=None):
    """The values of ``coefficients`` (a list of coefficient functions) at ``points``
    (reference coordinates, one row each; on the boundary with ``vb=BND``), as one row of
    their concatenated components per point.  Under MPI each point is evaluated on a rank
    whose part of the mesh holds it.  A point outside the mesh gets ``outside`` (a number)
    in every component, or, with ``outside=None``, raises GelsurfError."""
    def at(point):
        where = mesh(*map(float, point), VOL_or_BND=vb)
        if where.nr < 0:  # outside the mesh, or outside this rank's part of it
            return None
        return np.concatenate([np.atleast_1d(cf(where)) for cf in coefficients])

    parts = gather([at(point) for point in points], mesh)
    rows = [next((part[i] for part in parts if part[i] is not None), None) for i in range(len(points))]
    missing = [i for i, row in enumerate(rows) if row is None]
    if missing and outside is None:
        raise GelsurfError(f"point {tuple(points[missing[0]])} is not in the mesh")
    width = next((len(row) for row in rows if row is not None), 1)
    return np.array([np.full(width, outside, dtype=float) if row is None else row for row in rows])


def barrier() -> None:
    comm = world()
    if comm is not None:
        comm.Barrier()


def mesh(make_ngmesh, geometry=None) -> ngsolve.Mesh:
    """``ngsolve.Mesh`` of the netgen mesh that ``make_ngmesh()`` returns: serially as it is;
    on several ranks made on rank 0 alone (an error there is raised on every rank) and
    distributed over the others, which are given the ``geometry`` it was made from (without
    it, ``Mesh.Curve`` leaves their elements straight)."""
    comm = world()
    if comm is None:
        return ngsolve.Mesh(make_ngmesh())
    import netgen.meshing

    made = []
    on_root(lambda: made.append(make_ngmesh()))  # a meshing error stops every rank alike
    if comm.rank == 0:
        made[0].Distribute(comm)  # generated without comm=: with it, Distribute hangs
        return ngsolve.Mesh(made[0])
    part = netgen.meshing.Mesh.Receive(comm)
    if geometry is not None:
        part.SetGeometry(geometry)
    return ngsolve.Mesh(part)


def mesh_size(mesh) -> dict:
    """{"elements", "vertices"} of the whole mesh, over all its ranks."""
    comm = _comm(mesh)
    if comm is None:
        return {"elements": mesh.ne, "vertices": mesh.nv}
    return {"elements": comm.allreduce(mesh.ne), "vertices": ngsolve.H1(mesh, order=1).ndofglobal}


def total(value: float, mesh=None) -> float:
    """The sum of this rank's ``value`` over all ranks (of ``mesh``)."""
    comm = _comm(mesh)
    return value if comm is None else comm.allreduce(value)


def maximum(value: float, mesh=None) -> float:
    """The largest of the ranks' (of ``mesh``) ``value``."""
    comm = _comm(mesh)
    if comm is None:
        return value
    from mpi4py import MPI

    return comm.allreduce(value, op=MPI.MAX)


def largest(values, mesh=None, empty: float = 0.0) -> float:
    """The largest of ``values`` (an array of this rank's) over all ranks (of ``mesh``);
    ``empty`` if no rank has any (rank 0 holds no elements, so its arrays over them are empty)."""
    here = float(np.max(values)) if np.size(values) else -np.inf
    top = maximum(here, mesh)
    return empty if top == -np.inf else top


def abort(code: int) -> None:
    """End every rank with exit status ``code`` (after an error on this rank alone, the
    others would wait in their next collective call for ever)."""
    sys.stderr.flush()
    world().Abort(code)
