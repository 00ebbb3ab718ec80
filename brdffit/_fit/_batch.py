"""Many problems through the jitted solver: chunks of one compiled shape, the batch axis sharded over every
JAX device (jax.sharding, a one-dimensional mesh), and the Levenberg-Marquardt second pass for the
problems whose Gauss-Newton continuation failed."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from .._data._measurements import Measurements
from ._objective import Spec, grid_layout, sample_directions
from ._problem import pack, padded_length
from ._solve import RESULT_NAMES, Search, Solution, _continue_batch, _solve_batch, _solve_single, to_float32

if TYPE_CHECKING:
    from ._family import Route

RETRY_CHUNK = 32  # the batch size of the Levenberg-Marquardt second pass (about 5 % of varied problems need it)
# Problems a chunk on a CPU: a vmapped chunk runs every loop as long as its slowest problem, and on CPU cores the
# wider batch buys little. Measured (2 cores, 1024 blinn problems of 200 samples, device time a problem): 64 ->
# 0.80 ms with sigma and 1.6 ms without (the noise model's passes), 256 -> 1.0-1.2 and 1.9-2.5 ms; 16 and 32 no
# faster than 64. On an accelerator the wide batch is what fills it (256, not measured there).
CPU_CHUNK, ACCELERATOR_CHUNK = 64, 256
# Chunks dispatched and not yet fetched: the next one packs (and the last one's solutions are taken apart) while
# the device solves; more would only hold more results in device memory.
IN_FLIGHT = 2


def default_chunk_size() -> int:
    return CPU_CHUNK if jax.default_backend() == "cpu" else ACCELERATOR_CHUNK


def _mesh_sharding():
    """The batch axis over every device of every process (jax.devices() is global after jax.distributed)."""
    devices = jax.devices()
    mesh = jax.sharding.Mesh(np.array(devices), ("batch",))
    return NamedSharding(mesh, PartitionSpec("batch")), len(devices)


def _on_each_device(call, batched, replicated, sharding, n_dev):
    """``call(*batched, *replicated)`` with each device of the mesh solving its own slice of the chunk's batch, as
    a program of its own; the slices' results are put together as global jax.Arrays of ``sharding``.

    The problems are independent, so nothing passes between devices until the results are gathered. (A plain
    ``jit`` of the sharded batch partitions the vmapped while loops with a collective in each iteration: two
    CPU devices of one process deadlocked in it at 128 problems a device, measured. Under ``jax.shard_map``
    lineax's solves fail: their structure checks compare shardings, and see the manual axes' one.) Each process runs only its
    own devices' slices; with asynchronous dispatch the devices of a process run at the same time."""
    devices = list(sharding.mesh.devices.flat)
    local = set(jax.local_devices())
    size = len(jax.tree_util.tree_leaves(batched)[0]) // n_dev
    outs = []
    for k, device in enumerate(devices):
        if device in local:
            part = jax.tree_util.tree_map(lambda x, k=k: x[k * size:(k + 1) * size], batched)
            outs.append(call(*jax.device_put((*part, *replicated), device)))
    leaves = [jax.tree_util.tree_leaves(o) for o in outs]
    treedef = jax.tree_util.tree_structure(outs[0])
    whole = [jax.make_array_from_single_device_arrays((size * n_dev, *xs[0].shape[1:]), sharding, list(xs))
             for xs in zip(*leaves)]
    return jax.tree_util.tree_unflatten(treedef, whole)


def _on_grid(spec: Spec, data, m: Measurements, directions: int = 0) -> tuple | None:
    """One packed problem (of ``m``) on its channel grid, and the grid's directions (brdffit._fit._objective.
    grid_layout), padded to a bucket of directions as sample counts are; None where the grid does not apply or pay.
    A joint fit of one problem continues there. ``directions``: at least this many (a refit of a subset in the
    whole's program)."""
    if not spec.channels.joint:
        return None
    one = jax.tree_util.tree_map(lambda x: np.asarray(x)[0], data)
    return grid_layout(spec, one, directions=lambda d: max(padded_length(d), directions),
                       measured=m.by_direction(sample_directions))


def _dispatch_chunk(solve, spec: Spec, batched: tuple, replicated: tuple, sharding, n_dev: int):
    """One chunk through ``solve`` (a batch Program), on the one device or each device its own slice: dispatched,
    not waited for (JAX's asynchronous dispatch); :func:`_fetch` waits."""
    call = functools.partial(solve, spec)
    if n_dev == 1:
        return call(*batched, *replicated)
    return _on_each_device(call, batched, replicated, sharding, n_dev)


def _fetch(tree):
    """The whole result in this process: with several processes, each has only its shards, so gather them."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


def usable_workers(workers: int) -> int:
    """The threads that fit_many's groups of problems may run on: ``workers`` on one device, one across several
    devices or processes (the devices divide each chunk, and collectives must be issued in one order).

    One is the default. While one group's chunk runs in XLA, which releases the GIL, another group's host work
    can run (2 cores, 2000 problems without sigma: 5.4 -> 3.9 ms a problem), but concurrent executions on
    XLA's CPU runtime are not known to be free of deadlock on every machine: a batch that never returns is worse
    than one 40 % slower."""
    if jax.device_count() > 1 or jax.process_count() > 1:
        return 1
    return max(1, int(workers))


GROUP_CHUNKS = 4  # chunks a group at most: 1024 problems on 2 threads, groups of 256 -> 3.1, of 512 -> 3.2 ms a problem


def in_groups(solve: Callable[..., list], items: Sequence, chunk_size: int, workers: int,
              ahead: Callable[[list], object] | None = None) -> list:
    """``solve(group)`` for contiguous groups of ``items`` of whole chunks, on ``workers`` threads, the results in
    order (the same as one call: every problem's solve is its own, whichever chunk it is in).

    On one thread, given ``ahead`` (a group -> its first solve, dispatched: :func:`dispatch_ahead`), each group is
    ``solve(group, dispatched, next_ahead)``, and ``solve`` calls ``next_ahead()`` when its device work is done and
    its host work (judging its results) begins: the device solves the next group's search meanwhile."""
    items = list(items)
    span = chunk_size * max(1, min(GROUP_CHUNKS, -(-len(items) // (chunk_size * max(workers, 1)))))
    groups = [items[lo:lo + span] for lo in range(0, len(items), span)]
    if (workers <= 1 or len(groups) == 1) and ahead is not None:
        out: list = []
        current = ahead(groups[0])
        for k, group in enumerate(groups):
            following: list = []  # the next group's search, once dispatched (called within this iteration only)

            def next_ahead():
                if k + 1 < len(groups) and not following:
                    following.append(ahead(groups[k + 1]))

            out += solve(group, current, next_ahead)
            next_ahead()  # solve did not ask: the next group's search goes now
            current = following[0] if following else None
        return out
    if workers <= 1 or len(groups) == 1:
        return [r for g in groups for r in solve(g)]
    pool = ThreadPoolExecutor(min(workers, len(groups)))
    try:
        return [r for part in pool.map(solve, groups) for r in part]
    finally:  # on Ctrl-C or an error the groups not yet started are dropped, not run to the end
        pool.shutdown(wait=False, cancel_futures=True)


def batch_width(count: int, chunk_size: int) -> int:
    """The problems of every chunk of a batch of ``count``: ``chunk_size``, or for a smaller batch the power of two
    that holds it (the noise model's later passes run subsets of every size at this one width, so that one
    compilation serves them all, and a batch of 5 is not padded to 64)."""
    return 1 if count <= 1 else min(chunk_size, 1 << (count - 1).bit_length())


def starts_at(spec: Spec, estimates: Sequence[Mapping[str, float]]) -> list[Search]:
    """Continuations' starts at given parameter values (a fit of the same data minus a few samples starts at the
    whole's optimum); a value on a bound, or absent, starts at the middle of its unconstrained range."""
    out = []
    for values in estimates:
        u = np.array([float(tr.to_unconstrained(values.get(name, math.nan))) for name, tr in spec.nonlinear],
                     dtype=float)
        out.append(Search(np.where(np.isfinite(u), u, 0.0), np.asarray(0), np.asarray(1), np.asarray(1)))
    return out


def optimum_as_starts(spec: Spec, raws: Sequence[Solution]) -> list[Search]:
    """Solved problems' optima as the starts of continuations (their nonlinear parameters, unconstrained): the noise
    model's later passes continue from the previous pass's optimum instead of searching again. A value on a bound
    (no finite unconstrained form) keeps that search's own start."""
    names = list(spec.free_names)  # a computed property: read once, not once a problem
    picked = [(j, names.index(name), tr) for j, (name, tr) in enumerate(spec.nonlinear)]
    out = []
    for raw in raws:
        estimate = np.asarray(raw.estimate, dtype=float)
        search = raw.search
        u = np.array(search.u_start, dtype=float)
        for j, i, tr in picked:
            z = float(tr.to_unconstrained(estimate[i]))
            if np.isfinite(z):
                u[j] = z
        out.append(Search(u, search.search_steps, search.agree, search.search_stride))
    return out


def _as_search(search: Search, dtype) -> Search:
    """A search's leaves as host arrays of one set of dtypes, so that a first solve and a continuation meet the one
    compiled single-problem program."""
    return Search(np.asarray(search.u_start, dtype=np.dtype(dtype)), *(np.asarray(x, dtype=np.int32) for x in (
        search.search_steps, search.agree, search.search_stride)))


def _run_batch(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
               chunk_size: int, dtype, grid: np.ndarray, groups: np.ndarray, progress=None,
               route: Route | None = None, starts: Sequence[Search] | None = None,
               length: int | None = None, directions: int = 0, ahead: list | None = None) -> list[Solution]:
    """Solve every problem; those whose Gauss-Newton continuation failed continue again, from the same
    start, with Levenberg-Marquardt (a second, smaller compilation, paid only when some problem needs it).
    With a ``route`` (brdffit._fit._family), ``spec``'s model is solved in its family's program. With ``starts``
    (one :class:`Search` a problem, e.g. :func:`optimum_as_starts`), no search: each problem continues from its
    start. ``length``, ``directions``: pad every problem to at least this many samples (and its channel grid to this
    many directions) instead of its own buckets: refits of a subset run in the programs of the whole, already
    loaded. ``ahead``: the search's chunks, already dispatched (:func:`dispatch_ahead`), fetched here."""
    if route is not None:
        raws = _run_batch(route.spec, ms, route.fixed, cosine_weight, chunk_size, dtype, route.grid, route.groups,
                          progress, starts=None if starts is None else route.searches(starts))
        return [route.member(raw) for raw in raws]
    if ahead is not None:
        raws = [raw for item in ahead for raw in _collected(spec, *item, progress)]
    else:
        raws = _run_chunks(spec, ms, fixed, cosine_weight, chunk_size, dtype, (grid, groups),
                           searches=None if starts is None else list(starts), progress=progress, length=length,
                           directions=directions)
    retry = [i for i, raw in enumerate(raws) if int(raw.code) != 0 or not np.all(np.isfinite(raw.estimate))]
    if spec.continuation == "LevenbergMarquardt" or not retry:
        return raws
    safe = dataclasses.replace(spec, continuation="LevenbergMarquardt")
    # chunks of RETRY_CHUNK (the last padded with copies): one more batch shape, compiled once, not one per count
    retry_chunk = 1 if len(ms) == 1 else min(chunk_size, RETRY_CHUNK)
    picked = retry + [retry[-1]] * (-len(retry) % retry_chunk)
    searches = [raws[i].search for i in picked]
    again = _run_chunks(safe, [ms[i] for i in picked], fixed, cosine_weight, retry_chunk, dtype, (grid, groups),
                        searches=searches, length=length, directions=directions)
    for i, raw in zip(retry, again):
        why = RESULT_NAMES[int(raws[i].code)] if int(raws[i].code) < len(RESULT_NAMES) else "another outcome"
        raws[i] = dataclasses.replace(raw, continuation=f"LevenbergMarquardt (after GaussNewton: {why})")
    return raws


def _run_chunks(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
                chunk_size: int, dtype, grid_and_groups=None, searches: Sequence[Search] | None = None,
                progress=None, length: int | None = None, directions: int = 0) -> list[Solution]:
    """Chunks of problems through the jitted solver: the whole solve from the start grid, or (given
    ``searches``, one per problem) only the finish from each problem's search result. One problem alone goes
    through the one program that does both (``_solve_single``), told which by a flag. IN_FLIGHT chunks are
    dispatched ahead of the one being fetched."""
    out: list[Solution] = []
    in_flight: deque = deque()
    for item in _dispatched(spec, ms, fixed, cosine_weight, chunk_size, dtype, grid_and_groups, searches, length,
                            directions):
        in_flight.append(item)
        if len(in_flight) > IN_FLIGHT:
            out += _collected(spec, *in_flight.popleft(), progress)
    while in_flight:
        out += _collected(spec, *in_flight.popleft(), progress)
    return out


def dispatch_ahead(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
                   chunk_size: int, dtype, grid: np.ndarray, groups: np.ndarray) -> list:
    """Every chunk of a search of ``ms`` dispatched now and fetched later, by ``_run_batch(..., ahead=...)``:
    the device solves them while the host judges the batch before (:func:`in_groups`)."""
    return list(_dispatched(spec, ms, fixed, cosine_weight, chunk_size, dtype, (grid, groups)))


def _dispatched(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
                chunk_size: int, dtype, grid_and_groups, searches: Sequence[Search] | None = None,
                length: int | None = None, directions: int = 0):
    """Each chunk of ``ms`` packed and dispatched in turn, not waited for: (its solutions on the device, how many
    of its problems are real)."""
    sharding, n_dev = _mesh_sharding()
    length = max(length or 0, padded_length(max(len(m) for m in ms)))
    # Every chunk of a batch has chunk_size problems (a multiple of the device count; fit_many passes
    # batch_width), whatever the count: the noise model's later passes and their searches take subsets of every
    # size, and a chunk of each size was a compilation of its own (fit_many over 100 problems: 15 s, of which 0.5 s
    # solving). A short call pads with copies of its last problem, as the last chunk of every call does.
    chunk = -(-(chunk_size if len(ms) > 1 else 1) // n_dev) * n_dev
    for lo in range(0, len(ms), chunk):
        part = list(ms[lo:lo + chunk])
        n_real = len(part)
        part += [part[-1]] * (chunk - n_real)  # padding problems, dropped below
        data = pack(part, spec.kind, spec.quantity, cosine_weight, length=length, dtype=dtype, channels=spec.channels)
        fixed_arr = {k: np.full((len(part),), v, dtype=np.dtype(dtype)) for k, v in fixed.items()}
        grid, groups = grid_and_groups
        grid = np.asarray(grid, dtype=np.dtype(dtype))  # NumPy: jit transfers it with the call
        if len(part) == 1:  # searching or continuing, in one program: the search as one of its arguments
            found = _as_search(searches[lo], dtype) if searches is not None else _as_search(
                Search(np.zeros(grid.shape[1]), 0, 1, 1), dtype)
            batched = (data, fixed_arr, jax.tree_util.tree_map(lambda x: x[None], found))
            replicated = (grid, groups, np.bool_(searches is None))
            solve = _solve_single
        elif searches is None:
            batched, replicated, solve = (data, fixed_arr), (grid, groups), _solve_batch
        else:
            block = list(searches[lo:lo + chunk])
            block += [block[-1]] * (chunk - n_real)
            batched = (data, fixed_arr, jax.tree_util.tree_map(lambda *leaves: np.stack(leaves), *block))
            replicated, solve = (), _continue_batch
        on_grid = _on_grid(spec, data, part[0], directions) if len(part) == 1 and n_dev == 1 else None
        if dtype == jnp.float32:
            batched, replicated, on_grid = to_float32((batched, replicated, on_grid))
        if on_grid is not None:
            replicated = (*replicated, on_grid)
        args = (solve, spec, batched, replicated, sharding, n_dev)
        if dtype == jnp.float32:
            # single precision end to end: with x64 on, optimistix's own constants would promote to float64
            with jax.enable_x64(False):
                raw = _dispatch_chunk(*args)
        else:
            raw = _dispatch_chunk(*args)
        yield raw, n_real


def _collected(spec: Spec, raw, n_real: int, progress) -> list[Solution]:
    """A dispatched chunk's solutions, fetched, one a problem (its padding dropped)."""
    raw = dataclasses.replace(_fetch(raw), continuation=spec.continuation)  # once a chunk, not once a problem
    if progress is not None:
        progress(n_real)
    return [jax.tree_util.tree_map(lambda v, i=i: np.asarray(v[i]), raw) for i in range(n_real)]
