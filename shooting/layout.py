"""Index bookkeeping of the shooting system: unknowns, rows and segments."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .problem import MPBVP, Guess


@dataclass(frozen=True)
class Layout:
    """Where each unknown and each residual row lives.

    Unknown vector ``z`` (n_z,): node values of all segments (segment-major,
    ``(n_segments, n_states)`` flattened), then the unknown times, then the
    parameters.  Residual rows: continuity inside arcs, then the boundary
    conditions, then the interior conditions of points 1 .. n_arcs - 1.

    Attributes
    ----------
    n_states, n_parameters : int
    segments_per_arc : tuple of int, shape (n_arcs,)
    seg_arc : ndarray of int, shape (n_segments,)
        Arc index of each segment.
    seg_s0, seg_s1 : ndarray, shape (n_segments,)
        Normalised start and end of each segment inside its arc.
    time_col : ndarray of int, shape (n_arcs + 1,)
        Column of each arc-boundary time in ``z``, -1 where fixed.
    fixed_times : ndarray, shape (n_arcs + 1,)
        Values of the fixed times (``t0``, and ``tf`` unless free).
    p_col : int
        First column of the parameters.
    point_row, point_size : ndarray of int, shape (n_arcs,)
        First row and number of rows of point ``k`` (0: boundary, k >= 1:
        interior point k).
    """

    n_states: int
    n_parameters: int
    segments_per_arc: tuple[int, ...]
    seg_arc: npt.NDArray[np.int64]
    seg_s0: npt.NDArray[np.float64]
    seg_s1: npt.NDArray[np.float64]
    time_col: npt.NDArray[np.int64]
    fixed_times: npt.NDArray[np.float64]
    p_col: int
    point_row: npt.NDArray[np.int64]
    point_size: npt.NDArray[np.int64]

    @classmethod
    def build(cls, problem: MPBVP, segments_per_arc: tuple[int, ...]) -> "Layout":
        """Layout of ``problem`` with the given segments per arc."""
        n, n_arcs = problem.n_states, problem.n_arcs
        seg_arc = np.repeat(np.arange(n_arcs, dtype=np.int64), segments_per_arc)
        s0 = np.concatenate([np.arange(m) / m for m in segments_per_arc])
        s1 = np.concatenate([np.arange(1, m + 1) / m for m in segments_per_arc])
        n_seg = seg_arc.size
        time_col = -np.ones(n_arcs + 1, dtype=np.int64)
        time_col[1:n_arcs] = n_seg * n + np.arange(n_arcs - 1)
        if problem.free_final_time:
            time_col[n_arcs] = n_seg * n + n_arcs - 1
        fixed_times = np.full(n_arcs + 1, np.nan)
        fixed_times[0] = problem.t0
        if not problem.free_final_time:
            fixed_times[n_arcs] = problem.tf
        sizes = np.array((problem.n_boundary,) + problem.interior_sizes, dtype=np.int64)
        first = n * (n_seg - n_arcs)
        point_row = first + np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
        return cls(n_states=n, n_parameters=problem.n_parameters,
                   segments_per_arc=tuple(segments_per_arc), seg_arc=seg_arc,
                   seg_s0=s0, seg_s1=s1, time_col=time_col, fixed_times=fixed_times,
                   p_col=n_seg * n + problem.n_unknown_times, point_row=point_row,
                   point_size=sizes)

    @property
    def n_segments(self) -> int:
        """Total number of shooting segments."""
        return self.seg_arc.size

    @property
    def n_z(self) -> int:
        """Number of unknowns (= number of residual rows)."""
        return self.p_col + self.n_parameters

    def nnz_bound(self) -> int:
        """Upper bound on the non-zeros of the Jacobian (COO storage)."""
        n, n_p = self.n_states, self.n_parameters
        m = n + 2 + n_p
        n_times = self.time_col.size
        continuity = (self.n_segments - len(self.segments_per_arc)) * n * (m + 1)
        points = int(self.point_size.sum()) * (n_times + 2 * n + n_p + m)
        return continuity + points

    def times(self, z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Arc boundaries ``(n_arcs + 1,)`` encoded in ``z``."""
        return np.where(self.time_col >= 0, z[np.maximum(self.time_col, 0)], self.fixed_times)

    def node_values(self, z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Node values ``(n_segments, n_states)`` (a view into ``z``)."""
        return z[:self.n_segments * self.n_states].reshape(self.n_segments, self.n_states)

    def parameters(self, z: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Unknown parameters ``(n_parameters,)``."""
        return z[self.p_col:self.p_col + self.n_parameters]

    def node_times(self, times: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Physical time of each segment's node, shape (n_segments,)."""
        start = times[self.seg_arc]
        return start + self.seg_s0 * (times[self.seg_arc + 1] - start)

    def pack(self, guess: Guess) -> npt.NDArray[np.float64]:
        """Initial unknown vector from a guess.

        Raises
        ------
        ValueError
            If the guess has the wrong shape or evaluates to non-finite values.
        """
        times = guess.times
        if callable(guess.y):
            t_nodes = self.node_times(times)
            rows = []
            for t, arc in zip(t_nodes, self.seg_arc):
                value = np.asarray(guess.y(float(t), int(arc)), dtype=np.float64).ravel()
                if value.size != self.n_states:
                    raise ValueError(f"guess.y(t, arc) must return n_states = {self.n_states} "
                                     f"values, got {value.size}")
                rows.append(value)
            nodes = np.array(rows)
        else:
            nodes = guess.y
            if nodes.shape != (self.n_segments, self.n_states):
                raise ValueError(f"guess.y node array must have shape "
                                 f"{(self.n_segments, self.n_states)}, got {nodes.shape}")
        if not np.all(np.isfinite(nodes)):
            raise ValueError("guess.y evaluates to non-finite node values")
        z = np.empty(self.n_z)
        z[:self.n_segments * self.n_states] = nodes.ravel()
        unknown = self.time_col >= 0
        z[self.time_col[unknown]] = times[unknown]
        z[self.p_col:] = guess.parameters
        return z
