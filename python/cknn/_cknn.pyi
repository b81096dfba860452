# SPDX-License-Identifier: BSD-3-Clause
# Type stubs of the extension cknn._cknn (python/cknn_module.cpp): one entry per name and
# argument defined there. query returns Python scalars or arrays depending on the shapes of x
# and k, so its result is typed Any. _PointTree is the C++ side of cknn.cKDTree (_ckdtree.py).
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class KDTree:
    def __init__(
        self,
        space: str,
        *,
        dim: int | None = None,
        weights: tuple[float, float] | None = None,
    ) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def space(self) -> str: ...
    @property
    def weights(self) -> tuple[float, float] | None: ...
    def insert(self, points: npt.ArrayLike, workers: int = 1) -> npt.NDArray[np.int64]: ...
    def query(
        self,
        x: npt.ArrayLike,
        k: int = 1,
        eps: float = 0.0,
        distance_upper_bound: float = ...,
        workers: int = 1,
    ) -> tuple[Any, Any]: ...
    def query_ball_point(
        self, x: npt.ArrayLike, r: float, workers: int = 1
    ) -> npt.NDArray[np.int64] | list[npt.NDArray[np.int64]]: ...
    def erase(self, ids: int | npt.ArrayLike) -> int: ...
    def points(self, ids: int | npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def __len__(self) -> int: ...

class _PointTree:
    def __init__(
        self,
        data: npt.NDArray[np.float64],
        p: float,
        boxsize: npt.NDArray[np.float64] | None = None,
    ) -> None: ...
    @property
    def nodes(self) -> int: ...
    def with_exponent(self, p: float) -> _PointTree: ...
    def nearest(
        self,
        x: npt.NDArray[np.float64],
        k: int,
        eps: float,
        distance_upper_bound: float,
        threads: int,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]: ...
    def within(
        self, x: npt.NDArray[np.float64], radii: npt.NDArray[np.float64], threads: int
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]: ...
