# SPDX-License-Identifier: BSD-3-Clause
"""`cKDTree`: the interface of `scipy.spatial.cKDTree` over cknn's exact kd-tree.

The C++ class `cknn._cknn._PointTree` answers batches of k-nearest and radius queries (GIL
released, on `workers` threads); this module validates arguments, shapes answers as scipy does,
and builds pair lists, counts and sparse matrices from radius queries with numpy. A tree holds
one `_PointTree` per exponent p it has been asked for (p = 2 is built with the tree), all sharing
one copy of the points.
"""
import numbers
import os

import numpy as np

from ._cknn import _PointTree

_OUTPUT_TYPES_PAIRS = ("set", "ndarray")
_OUTPUT_TYPES_MATRIX = ("dok_matrix", "coo_matrix", "dict", "ndarray")
# Query rows per radius query when counting or collecting pairs: bounds the pairs held at once.
_PAIR_BLOCK = 1 << 14


def _float_array(value, name):
    """`value` as a float64 array; TypeError for complex values, ValueError for non-numbers."""
    try:
        array = np.asarray(value)
        if array.dtype.kind == "c":
            raise TypeError(f"cKDTree does not accept complex data ({name})")
        return array.astype(np.float64, copy=False)
    except ValueError as e:
        raise ValueError(f"{name} must be an array of numbers ({e})") from None


def _exponent(p):
    """p as a float, checked to be a Minkowski exponent (>= 1, or inf)."""
    p = float(p)
    if not p >= 1:
        raise ValueError(f"p must be >= 1 or inf (a Minkowski p-norm), got {p}")
    return p


def _nonnegative(value, name):
    """value as a float, checked to be >= 0 (inf allowed, NaN not)."""
    value = float(value)
    if not value >= 0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


def _threads(workers):
    """The thread count `workers` asks for: -1 means os.cpu_count(), None means 1."""
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral):
        raise ValueError(f"workers must be an integer, got {workers!r}")
    workers = int(workers)
    if workers == -1:
        count = os.cpu_count()
        if count is None:
            raise NotImplementedError(
                "Cannot determine the number of CPUs (os.cpu_count() returned None): "
                "pass workers >= 1 instead of -1")
        return count
    if workers < 1:
        raise ValueError(f"workers must be -1 or >= 1, got {workers}")
    return workers


def _ranks(k):
    """(largest rank, the 0-based columns to return or None for all of them) for k."""
    if isinstance(k, (numbers.Integral, np.integer)):
        k = int(k)
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        return k, None
    ranks = np.asarray(k) if k is not None else np.empty(0, dtype=object)
    if ranks.ndim != 1 or ranks.size == 0 or ranks.dtype.kind not in "iu":
        raise ValueError(f"k must be an integer or a sequence of integers >= 1, got {k!r}")
    if (ranks < 1).any():
        raise ValueError(f"every k must be >= 1, got {k!r}")
    return int(ranks.max()), ranks.astype(np.intp) - 1


def _ball_radius(r, eps):
    """The inclusive radius that answers an approximate ball query: r itself when eps = 0, else
    just below r * (1 + eps), so that every point returned is closer than r * (1 + eps)."""
    if eps == 0:
        return r
    return np.nextafter(r * (1 + eps), 0)


class cKDTree:
    """Exact kd-tree for nearest neighbours in R^m, a drop-in for `scipy.spatial.cKDTree`.

    Same constructor, attributes, methods and return conventions as scipy's cKDTree (any
    Minkowski p >= 1, periodic boxes, approximate search, threads); the tree is cknn's
    `kd_tree`, built once. Unlike scipy it refuses NaN and infinite coordinates and negative
    radii with ValueError.

    Parameters
    ----------
    data : array_like, shape (n, m)
        The points, finite. Converted to float64; copied when `copy_data` is True or when
        they are not already a C-contiguous float64 array.
    leafsize : int, optional
        Accepted for compatibility and kept as the attribute `leafsize` (>= 1); cknn's leaves
        hold a fixed 32 points. Default 16.
    compact_nodes : bool, optional
        Accepted for compatibility: regions are always shrunk to the points below each node.
    copy_data : bool, optional
        Whether `data` is copied even when it needs no conversion. The tree keeps its own copy
        of the points either way; this decides whether the attribute `data` is `data` itself.
    balanced_tree : bool, optional
        Accepted for compatibility: the tree is always split at medians.
    boxsize : array_like or float, optional
        Periods of a toroidal box, one per axis or one for all; 0 leaves an axis open. Points
        must lie in [0, boxsize) on periodic axes; queries anywhere are wrapped into the box.

    Attributes
    ----------
    data : ndarray of float64, shape (n, m)
        The points.
    n : int
        Number of points.
    m : int
        Coordinates per point.
    leafsize : int
        As given.
    maxes, mins : ndarray of float64, shape (m,)
        Per-axis largest and smallest coordinate (zeros when n = 0).
    boxsize : ndarray of float64, shape (m,), or None
        The periods (0 for an open axis), or None without a box.
    size : int
        Nodes (leaves and branches) of the tree.

    Raises
    ------
    ValueError
        For data that is not 2-D with m >= 1, NaN or infinite coordinates, leafsize < 1, a
        boxsize that is negative, not finite or of the wrong shape, or points outside the box.
    TypeError
        For complex data.

    Examples
    --------
    >>> t = cKDTree([[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]])
    >>> t.query([0.9, 0.1])
    (0.14142135623730948, 1)
    """

    def __init__(self, data, leafsize=16, compact_nodes=True, copy_data=False,
                 balanced_tree=True, boxsize=None):
        points = _float_array(data, "data")
        if copy_data or not points.flags.c_contiguous:
            points = np.array(points, order="C")
        if points.ndim != 2:
            raise ValueError(f"data must be 2 dimensions, shape (n, m); got shape {points.shape}")
        n, m = points.shape
        if m < 1:
            raise ValueError("data must have at least one coordinate per point (m >= 1)")
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():
            raise ValueError(f"data row {int(np.argmin(finite))} has a NaN or infinite coordinate")
        if isinstance(leafsize, bool) or not isinstance(leafsize, numbers.Integral):
            raise ValueError(f"leafsize must be an integer, got {leafsize!r}")
        if leafsize < 1:
            raise ValueError(f"leafsize must be at least 1, got {leafsize}")
        periods = None
        if boxsize is not None:
            periods = _float_array(boxsize, "boxsize")
            try:
                periods = np.array(np.broadcast_to(periods, (m,)))
            except ValueError:
                raise ValueError(f"boxsize must be a number or have shape ({m},), got shape "
                                 f"{periods.shape}") from None
            if not (np.isfinite(periods).all() and (periods >= 0).all()):
                raise ValueError(f"boxsize must be >= 0 and finite (0: an open axis), got {periods}")
            periodic = periods > 0
            if (points[:, periodic] < 0).any():
                raise ValueError("data has negative coordinates on a periodic axis: outside the "
                                 "periodic box [0, boxsize)")
            if (points[:, periodic] >= periods[periodic]).any():
                raise ValueError("data has coordinates >= boxsize on a periodic axis: outside the "
                                 "periodic box [0, boxsize)")
        self.data = points
        self.n, self.m = int(n), int(m)
        self.leafsize = int(leafsize)
        self.boxsize = periods
        self.maxes = points.max(axis=0) if n else np.zeros(m)
        self.mins = points.min(axis=0) if n else np.zeros(m)
        self._trees = {2.0: _PointTree(points, 2.0, periods)}
        self.size = self._trees[2.0].nodes

    def __reduce__(self):
        """Pickles as the constructor's arguments; the tree is rebuilt when unpickled.

        Returns
        -------
        state : tuple
            (type(self), (data, leafsize, True, False, True, boxsize)).
        """
        return (type(self), (self.data, self.leafsize, True, False, True, self.boxsize))

    def _tree(self, p):
        """The _PointTree for exponent p, built from the p = 2 tree's points on first use."""
        tree = self._trees.get(p)
        if tree is None:
            tree = self._trees.setdefault(p, self._trees[2.0].with_exponent(p))
        return tree

    def _queries(self, x):
        """x as a float64 array of shape (..., m), checked finite."""
        x = np.atleast_1d(_float_array(x, "x"))
        if x.shape[-1] != self.m:
            raise ValueError(f"x must consist of vectors of length {self.m} but has shape "
                             f"{x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("x has a NaN or infinite coordinate")
        return x

    def _within(self, rows, radii, p, threads):
        """(offsets, indices, distances) of every point within radii[i] of rows[i]."""
        rows = np.ascontiguousarray(rows.reshape(-1, self.m))
        radii = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
        return self._tree(p).within(rows, radii, threads)

    def _pairs(self, other, r, p, threads):
        """(i, j, d) for every point i of this tree within r of point j of `other`, in this
        tree's metric (its boxsize), by ascending j then i, in blocks of query rows."""
        for first in range(0, other.n, _PAIR_BLOCK):
            rows = other.data[first:first + _PAIR_BLOCK]
            offsets, i, d = self._within(rows, np.full(len(rows), r), p, threads)
            j = np.repeat(np.arange(first, first + len(rows), dtype=np.intp), np.diff(offsets))
            yield i, j, d

    def _other(self, other, method):
        """other, checked to be a cKDTree of the same dimension."""
        if not isinstance(other, cKDTree):
            raise ValueError(f"{method} needs another cknn.cKDTree, got {type(other).__name__}")
        if other.m != self.m:
            raise ValueError(f"Trees passed to {method} have different dimensionality "
                             f"({self.m} and {other.m})")
        return other

    def query(self, x, k=1, eps=0, p=2, distance_upper_bound=np.inf, workers=1):
        """Finds the k nearest points of each query point.

        Parameters
        ----------
        x : array_like, shape (..., m)
            Query points (finite).
        k : int or sequence of int, optional
            The number of neighbours, or the 1-based ranks to return (``[1, 3]``: the nearest
            and the third nearest). Default 1.
        eps : float, optional
            Approximation, >= 0: the i-th neighbour returned is within (1 + eps) times the true
            i-th distance. Default 0 (exact).
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        distance_upper_bound : float, optional
            Only neighbours strictly closer than this are returned (>= 0). Default inf.
        workers : int, optional
            Threads; -1 means os.cpu_count(). Default 1. Answers do not depend on it.

        Returns
        -------
        d : float or ndarray of float64
            Distances, ascending; inf for a missing neighbour. Shape x.shape[:-1] for an integer
            k = 1, x.shape[:-1] + (k,) for an integer k > 1, x.shape[:-1] + (len(k),) for a
            sequence; a float for a single point and k = 1.
        i : int or ndarray of intp
            Indices into `data`, shaped as `d`; `n` for a missing neighbour.

        Raises
        ------
        ValueError
            For a wrong shape, non-finite x, a bad k, eps < 0, p < 1, a negative or NaN bound,
            or workers that is neither -1 nor >= 1.
        NotImplementedError
            For workers = -1 where os.cpu_count() is unknown.
        """
        kmax, columns = _ranks(k)
        x = self._queries(x)
        eps = _nonnegative(eps, "eps")
        p = _exponent(p)
        bound = _nonnegative(distance_upper_bound, "distance_upper_bound")
        threads = _threads(workers)
        lead = x.shape[:-1]
        rows = np.ascontiguousarray(x.reshape(-1, self.m))
        found = min(kmax, self.n)  # at most n neighbours exist: the rest are missing
        if found == kmax:
            dd, ii = self._tree(p).nearest(rows, kmax, eps, bound, threads)
        else:
            dd = np.full((len(rows), kmax), np.inf)
            ii = np.full((len(rows), kmax), self.n, dtype=np.intp)
            if found:
                dd[:, :found], ii[:, :found] = self._tree(p).nearest(rows, found, eps, bound,
                                                                     threads)
        if columns is not None:
            dd, ii = dd[:, columns], ii[:, columns]
            shape = lead + (len(columns),)
        elif kmax == 1:
            shape = lead
        else:
            shape = lead + (kmax,)
        if not lead and not shape:
            return float(dd[0, 0]), int(ii[0, 0])
        return dd.reshape(shape), ii.reshape(shape)

    def query_ball_point(self, x, r, p=2.0, eps=0, workers=1, return_sorted=None,
                         return_length=False):
        """Finds every point within distance r of each query point.

        Parameters
        ----------
        x : array_like, shape (..., m)
            Query points (finite).
        r : float or array_like
            Radius, >= 0, or one per query point (broadcast to x.shape[:-1]). Inclusive.
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        eps : float, optional
            Approximation, >= 0: with eps > 0 the points closer than r * (1 + eps) are returned
            (all within r, none at r * (1 + eps) or beyond). Default 0.
        workers : int, optional
            Threads; -1 means os.cpu_count(). Default 1.
        return_sorted : bool or None, optional
            Accepted for compatibility: the indices are always sorted ascending.
        return_length : bool, optional
            Return the number of points instead of their indices. Default False.

        Returns
        -------
        result : list or ndarray of object or int or ndarray of intp
            For a single point, the list of indices (or their number); else an object array of
            shape x.shape[:-1] holding one list per point (or an intp array of counts).

        Raises
        ------
        ValueError
            For a wrong shape, non-finite x, a negative or NaN r, r that does not broadcast,
            eps < 0, p < 1 or a bad `workers`.
        """
        x = self._queries(x)
        lead = x.shape[:-1]
        radii = _float_array(r, "r")
        if not (radii >= 0).all():
            raise ValueError(f"r must be >= 0 (and not NaN), got {r!r}")
        try:
            radii = np.broadcast_to(radii, lead)
        except ValueError:
            raise ValueError(f"r has shape {radii.shape}, which does not broadcast to the query "
                             f"points' shape {lead}") from None
        eps = _nonnegative(eps, "eps")
        offsets, indices, _ = self._within(x, _ball_radius(radii, eps), _exponent(p),
                                           _threads(workers))
        if return_length:
            counts = np.diff(offsets).astype(np.intp)
            return int(counts[0]) if not lead else counts.reshape(lead)
        flat = indices.tolist()
        lists = [flat[b:e] for b, e in zip(offsets[:-1].tolist(), offsets[1:].tolist())]
        if not lead:
            return lists[0]
        result = np.empty(len(lists), dtype=object)
        for q, found in enumerate(lists):
            result[q] = found
        return result.reshape(lead)

    def query_ball_tree(self, other, r, p=2.0, eps=0):
        """Finds, for each point of this tree, the points of `other` within distance r.

        Distances are measured in this tree's metric (its boxsize).

        Parameters
        ----------
        other : cKDTree
            A tree of the same dimension.
        r : float
            Radius, >= 0. Inclusive.
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        eps : float, optional
            Approximation, >= 0, as in `query_ball_point`. Default 0.

        Returns
        -------
        results : list of lists
            results[i] lists, ascending, the indices into other.data near self.data[i].

        Raises
        ------
        ValueError
            For another dimension, a negative or NaN r, eps < 0 or p < 1.
        """
        other = self._other(other, "query_ball_tree")
        radius = _ball_radius(_nonnegative(r, "r"), _nonnegative(eps, "eps"))
        p = _exponent(p)
        parts = list(self._pairs(other, radius, p, 1))
        i = np.concatenate([b[0] for b in parts]) if parts else np.empty(0, np.intp)
        j = np.concatenate([b[1] for b in parts]) if parts else np.empty(0, np.intp)
        by_self = j[np.argsort(i, kind="stable")].tolist()  # stable: j stays ascending
        ends = np.cumsum(np.bincount(i, minlength=self.n)).tolist()
        return [by_self[b:e] for b, e in zip([0] + ends[:-1], ends)]

    def query_pairs(self, r, p=2.0, eps=0, output_type="set"):
        """Finds every pair of points of this tree within distance r.

        Parameters
        ----------
        r : float
            Radius, >= 0. Inclusive.
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        eps : float, optional
            Approximation, >= 0, as in `query_ball_point`. Default 0.
        output_type : {'set', 'ndarray'}, optional
            Default 'set'.

        Returns
        -------
        pairs : set of (int, int) or ndarray of intp, shape (npairs, 2)
            Pairs (i, j) with i < j; the array is sorted by i, then j.

        Raises
        ------
        ValueError
            For an unknown output_type, a negative or NaN r, eps < 0 or p < 1.
        """
        if output_type not in _OUTPUT_TYPES_PAIRS:
            raise ValueError(f"Invalid output type {output_type!r} (expected 'set' or 'ndarray')")
        radius = _ball_radius(_nonnegative(r, "r"), _nonnegative(eps, "eps"))
        p = _exponent(p)
        blocks = [np.column_stack((j[j < i], i[j < i])) for i, j, _ in
                  self._pairs(self, radius, p, 1)]
        pairs = np.concatenate(blocks).astype(np.intp) if blocks else np.empty((0, 2), np.intp)
        if output_type == "ndarray":
            return pairs
        return set(map(tuple, pairs.tolist()))

    def count_neighbors(self, other, r, p=2.0, weights=None, cumulative=True):
        """Counts the pairs (i of this tree, j of `other`) within each distance r.

        Distances are measured in this tree's metric (its boxsize).

        Parameters
        ----------
        other : cKDTree
            A tree of the same dimension.
        r : float or one-dimensional array_like
            Radii, >= 0. Inclusive.
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        weights : tuple, array_like or None, optional
            None: every pair counts 1. (self weights, other weights), either of them None: a
            pair counts the product of its points' weights. One array: the weights of both,
            allowed only when other is self.
        cumulative : bool, optional
            True: the pairs within r[i]. False: the pairs within r[i] but not r[i - 1] (r must
            then be non-decreasing). Default True.

        Returns
        -------
        result : int or float or ndarray
            A scalar for a scalar r, else one count per radius; int64 counts without weights,
            float64 sums with them.

        Raises
        ------
        ValueError
            For another dimension, r of more than one dimension, a negative or NaN radius, r
            decreasing with cumulative=False, weights of the wrong length, or one weights
            array for two different trees.
        """
        other = self._other(other, "count_neighbors")
        radii = _float_array(r, "r")
        if radii.ndim > 1:
            raise ValueError("r must be either a single value or a one-dimensional array of values")
        if not (radii >= 0).all():
            raise ValueError(f"r must be >= 0 (and not NaN), got {r!r}")
        scalar, radii = radii.ndim == 0, radii.reshape(-1)
        if not cumulative and (np.diff(radii) < 0).any():
            raise ValueError("r must be non-decreasing when cumulative=False")
        p = _exponent(p)
        if weights is None:
            own = theirs = None
        elif isinstance(weights, tuple):
            if len(weights) != 2:
                raise ValueError("weights must be (self weights, other weights) as a tuple")
            own, theirs = weights
        elif other is self:
            own = theirs = weights
        else:
            raise ValueError("Two different trees are used. Specify weights for both in a tuple.")
        own = self._weights(own, self.n)
        theirs = self._weights(theirs, other.n)
        weighted = own is not None or theirs is not None
        order = np.argsort(radii, kind="stable")
        sorted_radii = radii[order]
        per_bin = np.zeros(len(radii) + 1, dtype=np.float64 if weighted else np.int64)
        if len(radii):
            for i, j, d in self._pairs(other, sorted_radii[-1], p, 1):
                w = None
                if weighted:
                    w = (own[i] if own is not None else 1.0) * (
                        theirs[j] if theirs is not None else 1.0)
                bins = np.searchsorted(sorted_radii, d, side="left")  # the first r >= d
                per_bin += np.bincount(bins, weights=w, minlength=len(radii) + 1).astype(
                    per_bin.dtype)
        counts = np.empty(len(radii), dtype=per_bin.dtype)
        counts[order] = np.cumsum(per_bin[:-1])
        if not cumulative:
            counts = np.diff(counts, prepend=counts.dtype.type(0))
        if scalar:
            return counts[0].item()
        return counts

    @staticmethod
    def _weights(weights, n):
        """weights as a float64 array of shape (n,), or None."""
        if weights is None:
            return None
        weights = _float_array(weights, "weights")
        if weights.shape != (n,):
            raise ValueError(f"weights must have shape ({n},), got {weights.shape}")
        return weights

    def sparse_distance_matrix(self, other, max_distance, p=2.0, output_type="dok_matrix"):
        """The distances of every pair (i of this tree, j of `other`) within max_distance.

        Distances are measured in this tree's metric (its boxsize). Pairs at distance 0 are
        kept as explicit entries.

        Parameters
        ----------
        other : cKDTree
            A tree of the same dimension.
        max_distance : float
            Radius, >= 0. Inclusive.
        p : float, optional
            Minkowski exponent, >= 1 or inf. Default 2.
        output_type : {'dok_matrix', 'coo_matrix', 'dict', 'ndarray'}, optional
            Default 'dok_matrix' (the matrices need scipy).

        Returns
        -------
        result : scipy.sparse.dok_matrix, scipy.sparse.coo_matrix, dict or ndarray
            Shape (n, other.n) for the matrices; {(i, j): distance} for 'dict'; a record array
            with fields i, j (intp) and v (float64), sorted by i then j, for 'ndarray'.

        Raises
        ------
        ValueError
            For an unknown output_type, another dimension, a negative or NaN max_distance or
            p < 1.
        """
        if output_type not in _OUTPUT_TYPES_MATRIX:
            raise ValueError(f"Invalid output type {output_type!r} (expected one of "
                             f"{', '.join(_OUTPUT_TYPES_MATRIX)})")
        other = self._other(other, "sparse_distance_matrix")
        radius = _nonnegative(max_distance, "max_distance")
        p = _exponent(p)
        parts = list(self._pairs(other, radius, p, 1))
        i = np.concatenate([b[0] for b in parts]) if parts else np.empty(0, np.intp)
        j = np.concatenate([b[1] for b in parts]) if parts else np.empty(0, np.intp)
        v = np.concatenate([b[2] for b in parts]) if parts else np.empty(0)
        order = np.lexsort((j, i))
        i, j, v = i[order].astype(np.intp), j[order], v[order]
        if output_type == "ndarray":
            record = np.dtype([("i", np.intp), ("j", np.intp), ("v", np.float64)], align=True)
            result = np.empty(len(v), dtype=record)
            result["i"], result["j"], result["v"] = i, j, v
            return result
        if output_type == "dict":
            return dict(zip(zip(i.tolist(), j.tolist()), v.tolist()))
        from scipy.sparse import coo_matrix

        matrix = coo_matrix((v, (i, j)), shape=(self.n, other.n))
        return matrix if output_type == "coo_matrix" else matrix.todok()
