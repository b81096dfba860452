# SPDX-License-Identifier: BSD-3-Clause
"""Exact, dynamic, thread-safe nearest neighbours over R^n, SO(2), SO(3), SE(2) and SE(3).

The package re-exports `KDTree` and `__version__` (the version of the cknn CMake project it was
built from) from the compiled extension `cknn._cknn`, and `cKDTree`, a drop-in for
`scipy.spatial.cKDTree` over the same C++ tree. See `help(cknn.KDTree)`, `help(cknn.cKDTree)`.
"""
from ._ckdtree import cKDTree as cKDTree
from ._cknn import KDTree as KDTree
from ._cknn import __version__ as __version__

__all__ = ["KDTree", "cKDTree", "__version__"]
