# SPDX-License-Identifier: BSD-3-Clause
"""Exact, dynamic, thread-safe nearest neighbours over R^n, SO(2), SO(3), SE(2) and SE(3).

The package re-exports the compiled extension `cknn._cknn`: `KDTree` and `__version__` (the
version of the cknn CMake project it was built from). See `help(cknn.KDTree)`.
"""
from ._cknn import KDTree as KDTree
from ._cknn import __version__ as __version__

__all__ = ["KDTree", "__version__"]
