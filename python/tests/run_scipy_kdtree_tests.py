#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Runs scipy's own kd-tree tests (scipy/spatial/tests/test_kdtree.py of the installed scipy,
Debian's python3-scipy) against cknn.cKDTree.

The test file is read where scipy is installed, never stored here: its import of scipy's trees
is rewritten so that `cKDTree` is cknn.cKDTree and `KDTree` (the second class the tests
parametrize over) a subclass of it that adds nothing, the result is written to a temporary
folder and run by pytest with the tests of scipy internals in LEFT_OUT deselected. A name in
LEFT_OUT that no test has fails the run, so the list cannot go stale silently. Without scipy or
pytest it prints "scipy_kdtree_tests: skipped (...)" and exits 0.

    PYTHONPATH=build/release/python /usr/bin/python3 python/tests/run_scipy_kdtree_tests.py
"""
import re
import sys
import tempfile
from pathlib import Path

# Test functions, classes or Class.methods of test_kdtree.py not run, each with the reason.
LEFT_OUT = {
    "test_ckdtree_view": "walks scipy's cKDTreeNode objects (the `tree` attribute)",
    "test_kdtree_tree_access": "walks the node classes of scipy's pure-Python KDTree",
    "test_kdtree_comparisons": "orders KDTree.node objects, scipy's node class",
    "test_kdtree_duplicated_inputs": "checks scipy's node count and its root's split",
    "test_kdtree_weights": "calls _build_weights, scipy's private per-node weight sums",
    "test_ckdtree_memuse": "memory accounting of scipy's build (ru_maxrss)",
    "Test_rectangle": "scipy.spatial.Rectangle, scipy's helper class",
    "test_distance_l2": "the module-level function minkowski_distance",
    "test_distance_l1": "the module-level function minkowski_distance",
    "test_distance_linf": "the module-level function minkowski_distance",
    "test_distance_vectorization": "the module-level function minkowski_distance",
    "test_distance_matrix": "the module-level function distance_matrix",
    "test_distance_matrix_looping": "the module-level function distance_matrix",
    "test_kdtree_attributes": "the pure-Python KDTree's own default leafsize (10; cKDTree's is 16)",
    "test_kdtree_nan": "scipy's KDTree accepts NaN points; cknn.cKDTree refuses them (ValueError)",
    "Test_vectorization_KDTree.test_single_query":
        "the pure-Python KDTree's own index type for one point (a numpy integer; cKDTree's, "
        "checked by Test_vectorization_cKDTree, is int)",
}

# The import line of scipy's trees in test_kdtree.py, and what it becomes.
TREE_IMPORT = re.compile(r"^from scipy\.spatial import (.*)$", re.MULTILINE)
NODE_IMPORT = re.compile(r"^from scipy\.spatial\._ckdtree import cKDTreeNode\n", re.MULTILINE)
CKNN_TREES = '''from cknn import cKDTree


class KDTree(cKDTree):
    """cknn.cKDTree under the second name the tests parametrize over."""
'''


def skip(reason):
    print(f"scipy_kdtree_tests: skipped ({reason})")
    sys.exit(0)


def rewritten(source):
    """test_kdtree.py with scipy's KDTree and cKDTree replaced by cknn's."""
    found = [m for m in TREE_IMPORT.finditer(source) if "cKDTree" in m.group(1)]
    if len(found) != 1:
        sys.exit("scipy_kdtree_tests: the scipy test file no longer imports its trees in one "
                 "'from scipy.spatial import ...' line; update this runner")
    names = [n.strip() for n in found[0].group(1).split(",")]
    kept = [n for n in names if n not in ("KDTree", "cKDTree")]
    line = (f"from scipy.spatial import {', '.join(kept)}\n" if kept else "") + CKNN_TREES
    source = source[:found[0].start()] + line + source[found[0].end():]
    return NODE_IMPORT.sub("", source)  # cKDTreeNode: used only by test_ckdtree_view


class LeaveOut:
    """pytest plugin: deselects the tests named in LEFT_OUT and records which names matched."""

    def __init__(self):
        self.matched = set()

    def pytest_collection_modifyitems(self, config, items):
        kept, dropped = [], []
        for item in items:
            function = getattr(item, "originalname", item.name)
            names = {function}
            if item.cls is not None:
                names |= {item.cls.__name__, f"{item.cls.__name__}.{function}"}
            hit = names & LEFT_OUT.keys()
            self.matched |= hit
            (dropped if hit else kept).append(item)
        items[:] = kept
        config.hook.pytest_deselected(items=dropped)


def main():
    try:
        import pytest
    except ImportError:
        skip("pytest is not installed; Debian: python3-pytest")
    try:
        import scipy.spatial.tests
    except ImportError:
        skip("scipy or its tests are not installed; Debian: python3-scipy")
    original = Path(scipy.spatial.tests.__file__).with_name("test_kdtree.py")
    if not original.exists():
        skip(f"{original} is not installed")
    import cknn

    print(f"scipy_kdtree_tests: scipy {scipy.__version__}'s {original} against cknn "
          f"{cknn.__version__} ({cknn.__file__})")
    for name, reason in LEFT_OUT.items():
        print(f"  left out {name}: {reason}")
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "test_kdtree.py"
        target.write_text(rewritten(original.read_text()))
        (Path(folder) / "pytest.ini").write_text("[pytest]\n")
        plugin = LeaveOut()
        code = pytest.main([str(target), "-q", "-p", "no:cacheprovider", "--rootdir", folder,
                            "-c", str(Path(folder) / "pytest.ini")], plugins=[plugin])
    stale = LEFT_OUT.keys() - plugin.matched
    if stale:
        print(f"scipy_kdtree_tests: no test named {sorted(stale)}: update LEFT_OUT")
        return 1
    return int(code)


if __name__ == "__main__":
    sys.exit(main())
