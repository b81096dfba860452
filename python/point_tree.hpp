#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// The static point tree behind cknn.cKDTree (python/cknn/_ckdtree.py): registers the class
// `_PointTree` of the extension cknn._cknn (python/point_tree.cpp).
#include <pybind11/pybind11.h>

void bind_point_tree(pybind11::module_& m);
