# SPDX-License-Identifier: BSD-3-Clause
"""Run by python_install.cmake: `import cknn` loads the package installed in sys.argv[1]."""
import math
import os
import sys

import numpy as np

import cknn


def fail(why):
    sys.exit(f"python_install: {why}")


site = os.path.realpath(sys.argv[1])
where = os.path.realpath(cknn.__file__)  # site/cknn/__init__.py
if os.path.dirname(os.path.dirname(where)) != site:
    fail(f"imported {where}, not the copy installed in {site}")

t = cknn.KDTree("l2", dim=3)
ids = t.insert(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]))
if list(ids) != [0, 1, 2, 3] or len(t) != 4:
    fail(f"insert gave ids {list(ids)}, size {len(t)}")
d, i = t.query(np.array([[0.9, 0.1, 0.0]]), k=2)
want_d = [math.sqrt(0.02), math.sqrt(0.82)]
if [list(r) for r in i] != [[1, 0]] or not np.allclose(d, [want_d], rtol=1e-12, atol=0):
    fail(f"2-nearest of (0.9, 0.1, 0) is {i.tolist()} at {d.tolist()}, expected [[1, 0]] at {[want_d]}")
ball = t.query_ball_point(np.array([[0.0, 0.0, 0.0]]), 2.0)
if sorted(ball[0]) != [0, 1, 2]:
    fail(f"values within 2 of the origin: {ball[0]}, expected [0, 1, 2]")
print(f"cknn imported from {where}: insert, query and query_ball_point answer correctly")
