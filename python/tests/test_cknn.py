# SPDX-License-Identifier: BSD-3-Clause
"""cknn's Python module against scipy's cKDTree (R^n) and numpy brute force (rotations, poses),
and its attributes, docstrings and type stubs; cknn.cKDTree against scipy's cKDTree where
scipy's own tests (run_scipy_kdtree_tests.py) do not reach: mixed boxes, its bad-input errors
and pickling."""
import ast
import copy
import pickle
import re
import threading
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import cknn


def data(kind, n, d, rng):
    if kind == "random":
        return rng.uniform(-1, 1, (n, d))
    if kind == "clustered":
        centres = rng.uniform(-1, 1, (5, d))
        return centres[rng.integers(0, 5, n)] + rng.normal(0, 0.01, (n, d))
    return rng.integers(-2, 3, (n, d)).astype(float)  # duplicate-heavy


P = {"l1": 1, "l2": 2, "linf": np.inf}


@pytest.mark.parametrize("kind", ["random", "clustered", "duplicates"])
@pytest.mark.parametrize("metric", ["l1", "l2", "linf"])
@pytest.mark.parametrize("d", [3, 5])
def test_rn_equals_ckdtree(kind, metric, d):
    rng = np.random.default_rng(1)
    pts = data(kind, 3000, d, rng)
    q = np.concatenate([data(kind, 150, d, rng), pts[:50]])
    t = cknn.KDTree(metric, dim=d)
    assert list(t.insert(pts)) == list(range(len(pts)))
    assert len(t) == len(pts)
    ref = cKDTree(pts)
    p = P[metric]
    for k in (1, 7):
        d1, i1 = t.query(q, k=k)
        d2, i2 = ref.query(q, k=k, p=p)
        np.testing.assert_allclose(d1, d2, rtol=1e-12, atol=0)
        # ties may pick other ids: every id must be at its distance
        gap = pts[i1] - (q if k == 1 else q[:, None])
        np.testing.assert_allclose(np.linalg.norm(gap, ord=p, axis=-1), d1, rtol=1e-12)
    # distance_upper_bound (strict, like cKDTree) and eps
    ub = np.median(d2[:, -1])
    d1, i1 = t.query(q, k=7, distance_upper_bound=ub)
    d2, i2 = ref.query(q, k=7, p=p, distance_upper_bound=ub)
    np.testing.assert_array_equal(np.isinf(d1), np.isinf(d2))
    np.testing.assert_allclose(d1[np.isfinite(d1)], d2[np.isfinite(d2)], rtol=1e-12)
    assert (i1[np.isinf(d1)] == -1).all()
    exact, _ = ref.query(q, k=7, p=p)
    for eps in (0.1, 1.0):
        d1, _ = t.query(q, k=7, eps=eps)
        assert (d1 <= (1 + eps) * exact * (1 + 1e-12)).all()
    # single query shapes
    ds, js = t.query(q[0])
    assert isinstance(ds, float) and isinstance(js, int)
    dk, jk = t.query(q[0], k=3)
    assert dk.shape == (3,) and jk.dtype == np.int64
    # ball queries
    r = float(np.median(exact[:, 3]))
    got = t.query_ball_point(q, r)
    want = ref.query_ball_point(q, r, p=p)
    assert len(got) == len(q)
    for g, w in zip(got, want):
        assert g.dtype == np.int64
        np.testing.assert_array_equal(g, sorted(w))
    np.testing.assert_array_equal(t.query_ball_point(q[0], r), sorted(want[0]))


def quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def brute(space, pts, x, w=(1.0, 1.0)):
    if space == "so2":
        a = np.abs(pts[:, 0] - x[0]) % (2 * np.pi)
        return np.minimum(a, 2 * np.pi - a)
    if space == "so3":
        return np.arccos(np.clip(np.abs(pts @ x), 0, 1))
    if space == "se2":
        position = np.linalg.norm(pts[:, :2] - x[:2], axis=1)
        return w[0] * position + w[1] * brute("so2", pts[:, 2:], x[2:])
    position = np.linalg.norm(pts[:, :3] - x[:3], axis=1)
    return w[0] * position + w[1] * brute("so3", pts[:, 3:], x[3:])


def make(space, n, rng):
    if space == "so2":
        return rng.uniform(-np.pi, np.pi, (n, 1))
    if space == "so3":
        return quats(rng, n)
    if space == "se2":
        return np.column_stack([rng.uniform(-1, 1, (n, 2)), rng.uniform(-np.pi, np.pi, n)])
    return np.column_stack([rng.uniform(-1, 1, (n, 3)), quats(rng, n)])


@pytest.mark.parametrize("space", ["so2", "so3", "se2", "se3"])
def test_rotations_and_poses_equal_brute_force(space):
    rng = np.random.default_rng(2)
    w = (1.0, 10.0)
    t = cknn.KDTree(space, weights=w) if space in ("se2", "se3") else cknn.KDTree(space)
    pts = make(space, 2000, rng)
    t.insert(pts[:1000])
    t.insert(pts[1000:])  # into a non-empty tree
    q = make(space, 60, rng)
    d, i = t.query(q, k=5)
    d8, _ = t.query(q, k=5, workers=-1, eps=0.5)
    r = float(np.median(d[:, 2]))
    balls = t.query_ball_point(q, r)
    for j, x in enumerate(q):
        b = brute(space, pts, x, w)
        np.testing.assert_allclose(d[j], np.sort(b)[:5], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(b[i[j]], d[j], rtol=1e-9, atol=1e-12)
        assert (d8[j] <= 1.5 * np.sort(b)[:5] + 1e-12).all()
        np.testing.assert_array_equal(balls[j], np.flatnonzero(b <= r))


def test_workers_all_equal_one():
    rng = np.random.default_rng(3)
    t = cknn.KDTree("l2", dim=3)
    t.insert(rng.uniform(size=(20000, 3)), workers=-1)
    q = rng.uniform(size=(5000, 3))
    for a, b in zip(t.query(q, k=4, workers=1), t.query(q, k=4, workers=-1)):
        np.testing.assert_array_equal(a, b)
    one, every = t.query_ball_point(q, 0.05, workers=1), t.query_ball_point(q, 0.05, workers=-1)
    for a, b in zip(one, every):
        np.testing.assert_array_equal(a, b)


def test_erase_removes_ids():
    rng = np.random.default_rng(4)
    pts = rng.uniform(size=(3000, 3))
    t = cknn.KDTree("l2", dim=3)
    ids = t.insert(pts)
    gone = ids[::3]
    assert t.erase(gone) == len(gone)
    assert t.erase(gone[:10]) == 0
    assert len(t) == len(pts) - len(gone)
    keep = np.setdiff1d(ids, gone)
    ref = cKDTree(pts[keep])
    q = rng.uniform(size=(200, 3))
    d1, i1 = t.query(q, k=3)
    d2, i2 = ref.query(q, k=3)
    np.testing.assert_allclose(d1, d2, rtol=1e-12)
    assert not np.isin(i1, gone).any()


def test_threads_inserting_and_querying_end_with_exact_set():
    rng = np.random.default_rng(5)
    t = cknn.KDTree("se3", weights=(1.0, 100.0))
    chunks = [make("se3", 4000, np.random.default_rng(10 + c)) for c in range(4)]
    got = [None] * 4
    errors = []

    def writer(c):
        got[c] = t.insert(chunks[c])

    def reader():
        try:
            for _ in range(20):
                d, _ = t.query(make("se3", 200, rng), k=3)
                assert ((d >= 0) | np.isinf(d)).all()
        except Exception as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=writer, args=(c,)) for c in range(4)]
    threads += [threading.Thread(target=reader) for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert len(t) == 16000
    all_ids = np.concatenate(got)
    np.testing.assert_array_equal(np.sort(all_ids), np.arange(16000))
    pts = np.empty((16000, 7))
    for c in range(4):
        pts[got[c]] = chunks[c]
    d, i = t.query(pts, k=1)  # every stored pose finds itself
    np.testing.assert_array_equal(d, 0)
    np.testing.assert_array_equal(i, np.arange(16000))


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda t: t.insert(np.ones((2, 4))), "shape"),
        (lambda t: t.insert([[0, np.nan, 0]]), "nan"),
        (lambda t: t.insert([[0, 0, np.inf]]), "inf"),
        (lambda t: t.insert("abc"), "array"),
        (lambda t: t.query([0, 0], k=1), "shape"),
        (lambda t: t.query([0, 0, 0], k=0), "k must be"),
        (lambda t: t.query([0, 0, 0], eps=-1), "eps"),
        (lambda t: t.query([0, 0, 0], distance_upper_bound=-1), "distance_upper_bound"),
        (lambda t: t.query([[0, 0, 0], [0, np.nan, 0]]), "query 1"),
        (lambda t: t.query([0, 0, 0], workers=0), "workers"),
        (lambda t: t.query_ball_point([0, 0, 0], -0.5), "r must be"),
        (lambda t: t.query_ball_point([0, 0, 0], np.nan), "r must be"),
        (lambda t: t.erase([10**6]), "never returned"),
        (lambda t: t.erase([-1]), "never returned"),
        (lambda t: t.erase([1.5]), "integers"),
    ],
)
def test_bad_input_raises_value_error_and_changes_nothing(call, message):
    t = cknn.KDTree("l2", dim=3)
    t.insert(np.zeros((5, 3)))
    with pytest.raises(ValueError, match=message):
        call(t)
    assert len(t) == 5
    assert list(t.insert(np.ones(3))) == [5]


@pytest.mark.parametrize(
    "make_tree, message",
    [
        (lambda: cknn.KDTree("l3", dim=3), "unknown space"),
        (lambda: cknn.KDTree("l2"), "needs dim"),
        (lambda: cknn.KDTree("l2", dim=0), "dim must be"),
        (lambda: cknn.KDTree("so3", dim=4), "dim= is only"),
        (lambda: cknn.KDTree("l2", dim=3, weights=(1, 1)), "weights= is only"),
        (lambda: cknn.KDTree("se3", weights=(1, -1)), "weight"),
    ],
)
def test_bad_construction_raises_value_error(make_tree, message):
    with pytest.raises(ValueError, match=message):
        make_tree()


def test_quaternion_off_unit_is_rejected_and_tree_unchanged():
    t = cknn.KDTree("se3")
    t.insert([0, 0, 0, 0, 0, 0, 1])
    with pytest.raises(ValueError, match="quaternion"):
        t.insert([[0, 0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 0, 0, 1.01]])
    assert len(t) == 1
    with pytest.raises(ValueError, match="quaternion"):
        cknn.KDTree("so3").query([0, 0, 0, 2])


def test_version_is_the_cmake_project_version():
    cmake = (Path(__file__).parents[2] / "CMakeLists.txt").read_text()
    assert cknn.__version__ == re.search(r"project\(cknn VERSION ([0-9.]+)", cmake).group(1)


@pytest.mark.parametrize(
    "args, kwargs, dim, weights",
    [
        (("l2",), {"dim": 3}, 3, None),
        (("linf",), {"dim": 12}, 12, None),
        (("so2",), {}, 1, None),
        (("so3",), {}, 4, None),
        (("se2",), {}, 3, (1.0, 1.0)),
        (("se3",), {"weights": (1, 100.0)}, 7, (1.0, 100.0)),
    ],
)
def test_repr_and_read_only_properties(args, kwargs, dim, weights):
    t = cknn.KDTree(*args, **kwargs)
    assert (t.space, t.dim, t.weights) == (args[0], dim, weights)
    tail = f", weights={weights!r})" if weights else ")"
    assert repr(t) == f"KDTree(space={args[0]!r}, dim={dim}, n=0{tail}"
    rng = np.random.default_rng(6)
    ids = t.insert(rng.uniform(size=(5, dim)) if "dim" in kwargs else make(args[0], 5, rng))
    t.erase(ids[:2])
    assert repr(t) == f"KDTree(space={args[0]!r}, dim={dim}, n=3{tail}"
    for name in ("space", "dim", "weights"):
        with pytest.raises(AttributeError):
            setattr(t, name, getattr(t, name))


def test_points_returns_the_rows_stored_under_ids():
    rng = np.random.default_rng(7)
    pts = make("se3", 300, rng)
    t = cknn.KDTree("se3")
    ids = np.concatenate([t.insert(pts[:100]), t.insert(pts[100:])])
    order = rng.permutation(ids)
    got = t.points(order)
    assert got.shape == (300, 7) and got.dtype == np.float64
    np.testing.assert_array_equal(got, pts[order])
    np.testing.assert_array_equal(t.points(int(ids[5])), pts[5])
    assert t.points(ids[5]).shape == (7,)
    assert t.points([]).shape == (0, 7)
    t.erase(ids[:10])  # the store keeps erased rows
    np.testing.assert_array_equal(t.points(ids[:10]), pts[:10])
    for bad, message in (([300], "never returned"), ([-1], "never returned"),
                         ([0.5], "integers"), ([[0, 1]], "one-dimensional")):
        with pytest.raises(ValueError, match=message):
            t.points(bad)


def public(cls):
    special = {n for n in ("__init__", "__len__") if n in vars(cls)}
    return {n for n in dir(cls) if not n.startswith("_")} | special


def test_every_method_and_property_has_a_numpy_style_docstring():
    assert "Parameters\n----------\nspace : str" in cknn.KDTree.__doc__
    for name in public(cknn.KDTree) | {"__repr__"}:
        member = getattr(cknn.KDTree, name)
        doc = member.__doc__
        if isinstance(member, property):
            assert re.match(r"\w.*: ", doc), name  # "type: description"
            continue
        if name != "__init__":  # whose parameters are the class docstring's
            assert "\nReturns\n-------\n" in doc, name
        if name not in ("__init__", "__len__", "__repr__"):
            assert "\nParameters\n----------\n" in doc, name


@pytest.mark.parametrize("class_name", ["KDTree", "_PointTree"])
def test_type_stubs_name_every_member_and_argument(class_name):
    folder = Path(cknn.__file__).parent
    assert (folder / "py.typed").exists()
    stub = ast.parse((folder / "_cknn.pyi").read_text())
    assert any(isinstance(n, ast.AnnAssign) and n.target.id == "__version__" for n in stub.body)
    classes = {n.name for n in stub.body if isinstance(n, ast.ClassDef)}
    assert classes == {n for n in vars(cknn._cknn) if isinstance(getattr(cknn._cknn, n), type)}
    (cls,) = [n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == class_name]
    extension_class = getattr(cknn._cknn, class_name)
    defs = {f.name: f for f in cls.body if isinstance(f, ast.FunctionDef)}
    assert set(defs) == public(extension_class)
    for name, f in defs.items():
        member = getattr(extension_class, name)
        is_property = any(getattr(d, "id", None) == "property" for d in f.decorator_list)
        assert is_property == isinstance(member, property), name
        if is_property:
            continue
        signature = member.__doc__.splitlines()[0]  # pybind11's "name(self: ..., x: ...) -> ..."
        want = re.findall(r"(\w+): ", signature[signature.index("(") :])
        assert [a.arg for a in f.args.args + f.args.kwonlyargs] == want, name


@pytest.mark.parametrize("space", ["l1", "l2", "linf", "so2", "so3", "se2", "se3"])
@pytest.mark.parametrize("protocol", [2, pickle.HIGHEST_PROTOCOL])
def test_pickle_round_trips_ids_rows_erasures_and_answers(space, protocol):
    rng = np.random.default_rng(11)
    if space in ("l1", "l2", "linf"):
        tree, pts = cknn.KDTree(space, dim=4), rng.uniform(-1, 1, (600, 4))
    else:
        kwargs = {"weights": (1.0, 7.0)} if space in ("se2", "se3") else {}
        tree, pts = cknn.KDTree(space, **kwargs), make(space, 600, rng)
    tree.insert(pts)
    gone = rng.choice(600, 150, replace=False)
    tree.erase(gone)
    back = pickle.loads(pickle.dumps(tree, protocol=protocol))
    assert repr(back) == repr(tree) and back.space == tree.space and back.weights == tree.weights
    assert np.array_equal(back.points(np.arange(600)), tree.points(np.arange(600)))
    queries = rng.uniform(-1, 1, (50, 4)) if space in ("l1", "l2", "linf") else make(space, 50, rng)
    for k in (1, 5):
        d0, i0 = tree.query(queries, k=k)
        d1, i1 = back.query(queries, k=k)
        assert np.array_equal(d0, d1) and np.array_equal(i0, i1)
    assert not np.isin(back.query(pts, k=1)[1], gone).any()  # erased ids stay erased
    assert np.array_equal(back.insert(pts[:3]), [600, 601, 602])  # ids continue where they were
    assert len(copy.deepcopy(back)) == len(back)


@pytest.mark.parametrize(
    "state, message",
    [
        ((2, "l2", 3, None, np.zeros((1, 3)), np.array([0])), "format 2"),
        ((1, "l2", 3, None, np.zeros((1, 3))), "not a pickled"),
        ((1, "l7", 3, None, np.zeros((1, 3)), np.array([0])), "unknown space"),
        ((1, "l2", 3, None, np.zeros((1, 4)), np.array([0])), "wrong shape"),
        ((1, "l2", 3, None, np.zeros((2, 3)), np.array([1, 1])), "not below"),
        ((1, "l2", 3, None, np.zeros((2, 3)), np.array([0, 2])), "not below"),
        ((1, "l2", 3, None, np.array([[0.0, np.nan, 0.0]]), np.array([0])), "row 0"),
        ((1, "so3", None, None, np.array([[0.0, 0.0, 0.0, 2.0]]), np.array([0])), "quaternion"),
    ],
)
def test_a_bad_pickle_is_refused_with_value_error(state, message):
    tree = cknn.KDTree.__new__(cknn.KDTree)  # what pickle.loads makes before it sets the state
    with pytest.raises(ValueError, match=message):
        tree.__setstate__(state)


# ---- cknn.cKDTree: what scipy's own tests (run_scipy_kdtree_tests.py) do not cover ----------


def ckdtree_pair(rng, boxsize=None, n=400, m=3):
    pts = rng.uniform(0, 1, (n, m))
    return pts, cknn.cKDTree(pts, boxsize=boxsize), cKDTree(pts, boxsize=boxsize)


@pytest.mark.parametrize("boxsize", [None, 1.0, (1.0, 0.0, 1.0), (0.0, 0.0, 0.0)])
@pytest.mark.parametrize("p", [1, 1.5, 2, 7, np.inf])
def test_ckdtree_equals_scipy_for_boxes_and_exponents(boxsize, p):
    rng = np.random.default_rng(20)
    pts, mine, ref = ckdtree_pair(rng, boxsize)
    q = rng.uniform(-1, 2, (100, 3))  # outside the box too: wrapped on periodic axes
    d1, i1 = mine.query(q, k=6, p=p)
    d2, i2 = ref.query(q, k=6, p=p)
    np.testing.assert_allclose(d1, d2, rtol=1e-12)
    np.testing.assert_array_equal(i1, i2)
    r = float(np.median(d2[:, 3]))
    for a, b in zip(mine.query_ball_point(q, r, p=p), ref.query_ball_point(q, r, p=p)):
        assert a == sorted(b)
    radii = [0.0, r / 2, r]
    np.testing.assert_array_equal(mine.count_neighbors(mine, radii, p=p),
                                  ref.count_neighbors(ref, radii, p=p))
    assert mine.query_pairs(r, p=p) == ref.query_pairs(r, p=p)


@pytest.mark.parametrize("scale", [1e-100, 1.0, 1e100])
def test_ckdtree_equals_scipy_on_degenerate_and_extreme_data(scale):
    rng = np.random.default_rng(25)
    same = np.full((300, 3), 0.25 * scale)
    for pts in (rng.uniform(size=(300, 3)) * scale, same, same[:1]):
        mine, ref = cknn.cKDTree(pts, leafsize=1), cKDTree(pts, leafsize=1)
        q = rng.uniform(size=(40, 3)) * scale
        for p in (1, 2, np.inf):
            d1, i1 = mine.query(q, k=5, p=p)
            d2, i2 = ref.query(q, k=5, p=p)
            np.testing.assert_allclose(d1, d2, rtol=1e-12)
            assert ((i1 < len(pts)) == (i2 < len(pts))).all()  # ties: any of the equal points
            assert (i1 == len(pts)).sum() == 40 * max(0, 5 - len(pts))
            for r in (0.0, 0.3 * scale):
                np.testing.assert_array_equal(mine.count_neighbors(mine, r, p=p),
                                              ref.count_neighbors(ref, r, p=p))


def test_ckdtree_attributes_follow_scipy():
    rng = np.random.default_rng(21)
    pts, mine, ref = ckdtree_pair(rng, (1.0, 0.0, 1.0))
    for name in ("n", "m", "leafsize"):
        assert getattr(mine, name) == getattr(ref, name) and type(getattr(mine, name)) is int
    for name in ("maxes", "mins", "boxsize", "data"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(ref, name))
    assert mine.data is pts  # float64, C-contiguous and copy_data=False: not copied
    assert cknn.cKDTree(pts, copy_data=True).data is not pts
    assert cknn.cKDTree(pts).boxsize is None and cknn.cKDTree(pts).size >= 1
    empty = cknn.cKDTree(np.empty((0, 2)))
    assert (empty.n, empty.m) == (0, 2) and list(empty.maxes) == [0, 0]
    d, i = empty.query([[0.5, 0.5]], k=3)
    assert np.isinf(d).all() and (i == 0).all()


def test_ckdtree_weighted_counts_and_sparse_matrices_equal_scipy():
    rng = np.random.default_rng(22)
    a, b = rng.uniform(size=(60, 2)), rng.uniform(size=(80, 2))
    a[:5] = b[:5]  # pairs at distance 0
    wa, wb = rng.uniform(size=60), rng.uniform(size=80)
    mine_a, mine_b, ref_a, ref_b = cknn.cKDTree(a), cknn.cKDTree(b), cKDTree(a), cKDTree(b)
    r = np.array([0.0, 0.05, 0.1, 0.1, 0.3])
    for weights in [(wa, wb), (wa, None), (None, wb)]:
        for cumulative in (True, False):
            np.testing.assert_allclose(
                mine_a.count_neighbors(mine_b, r, weights=weights, cumulative=cumulative),
                ref_a.count_neighbors(ref_b, r, weights=weights, cumulative=cumulative))
    np.testing.assert_allclose(mine_a.count_neighbors(mine_a, 0.2, weights=wa),
                               ref_a.count_neighbors(ref_a, 0.2, weights=wa))
    assert isinstance(mine_a.count_neighbors(mine_b, 0.2), int)
    for kind in ("dok_matrix", "coo_matrix"):
        got, want = (t.sparse_distance_matrix(u, 0.2, output_type=kind)
                     for t, u in ((mine_a, mine_b), (ref_a, ref_b)))
        assert got.nnz == want.nnz  # explicit zeros kept, as scipy keeps them
        np.testing.assert_allclose(got.toarray(), want.toarray(), rtol=1e-12)
    got = mine_a.sparse_distance_matrix(mine_b, 0.2, output_type="dict")
    want = ref_a.sparse_distance_matrix(ref_b, 0.2, output_type="dict")
    assert got.keys() == want.keys()
    np.testing.assert_allclose([got[k] for k in want], list(want.values()), rtol=1e-12)
    rec = mine_a.sparse_distance_matrix(mine_b, 0.2, output_type="ndarray")
    assert rec.dtype == ref_a.sparse_distance_matrix(ref_b, 0.2, output_type="ndarray").dtype
    assert sorted(zip(rec["i"].tolist(), rec["j"].tolist())) == sorted(want)


def test_ckdtree_workers_and_exponents_do_not_change_answers():
    rng = np.random.default_rng(23)
    pts, mine, _ = ckdtree_pair(rng, n=20000)
    q = rng.uniform(size=(3000, 3))
    for p in (2, 3):
        one, every = mine.query(q, k=4, p=p, workers=1), mine.query(q, k=4, p=p, workers=-1)
        for a, b in zip(one, every):
            np.testing.assert_array_equal(a, b)
        assert (mine.query_ball_point(q, 0.02, p=p, workers=2)
                == mine.query_ball_point(q, 0.02, p=p)).all()


@pytest.mark.parametrize("boxsize", [None, 1.0, (1.0, 0.0, 1.0)])
@pytest.mark.parametrize("protocol", [2, pickle.HIGHEST_PROTOCOL])
def test_ckdtree_pickle_round_trips(boxsize, protocol):
    rng = np.random.default_rng(24)
    pts, mine, _ = ckdtree_pair(rng, boxsize)
    mine.query(pts[:3], p=3)  # a tree for p = 3 exists too; the pickle holds only the points
    back = pickle.loads(pickle.dumps(mine, protocol=protocol))
    assert type(back) is cknn.cKDTree and (back.n, back.m, back.leafsize) == (mine.n, mine.m, 16)
    np.testing.assert_array_equal(back.data, mine.data)
    assert (back.boxsize is None) == (boxsize is None)
    if boxsize is not None:
        np.testing.assert_array_equal(back.boxsize, mine.boxsize)
    q = rng.uniform(-1, 2, (50, 3))
    for p in (1, 2, 3):
        for a, b in zip(back.query(q, k=5, p=p), mine.query(q, k=5, p=p)):
            np.testing.assert_array_equal(a, b)
    assert copy.deepcopy(mine).query(q[0]) == mine.query(q[0])


def ckdtree_small():
    return cknn.cKDTree(np.linspace(0, 0.9, 12).reshape(4, 3))


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: cknn.cKDTree([[0.0, np.nan]]), "row 0 has a NaN"),
        (lambda: cknn.cKDTree([[0.0, 1.0], [np.inf, 0.0]]), "row 1 has a NaN or infinite"),
        (lambda: cknn.cKDTree(np.zeros(4)), "2 dimensions"),
        (lambda: cknn.cKDTree(np.zeros((3, 0))), "at least one coordinate"),
        (lambda: cknn.cKDTree([["a", "b"]]), "array of numbers"),
        (lambda: cknn.cKDTree(np.zeros((3, 2)), leafsize=0), "leafsize"),
        (lambda: cknn.cKDTree(np.zeros((3, 2)), boxsize=-1.0), "boxsize must be >= 0"),
        (lambda: cknn.cKDTree(np.zeros((3, 2)), boxsize=np.nan), "boxsize must be >= 0"),
        (lambda: cknn.cKDTree(np.zeros((3, 2)), boxsize=np.inf), "boxsize must be >= 0"),
        (lambda: cknn.cKDTree(np.zeros((3, 2)), boxsize=[1, 2, 3]), r"shape \(2,\)"),
        (lambda: cknn.cKDTree(np.full((3, 2), -0.5), boxsize=1.0), "negative coordinates"),
        (lambda: cknn.cKDTree(np.ones((3, 2)), boxsize=1.0), ">= boxsize"),
    ],
)
def test_ckdtree_bad_construction_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda t: t.query([0.0, 0.0]), "vectors of length 3"),
        (lambda t: t.query([[0.0, np.nan, 0.0]]), "NaN or infinite"),
        (lambda t: t.query([0.0, 0.0, 0.0], k=0), "k must be >= 1"),
        (lambda t: t.query([0.0, 0.0, 0.0], k=[1, 0]), "every k"),
        (lambda t: t.query([0.0, 0.0, 0.0], k=1.5), "k must be an integer"),
        (lambda t: t.query([0.0, 0.0, 0.0], p=0.5), "p must be >= 1"),
        (lambda t: t.query([0.0, 0.0, 0.0], p=np.nan), "p must be >= 1"),
        (lambda t: t.query([0.0, 0.0, 0.0], eps=-1), "eps must be >= 0"),
        (lambda t: t.query([0.0, 0.0, 0.0], distance_upper_bound=-1), "distance_upper_bound"),
        (lambda t: t.query([0.0, 0.0, 0.0], workers=0), "workers must be -1 or >= 1"),
        (lambda t: t.query([0.0, 0.0, 0.0], workers=1.0), "workers must be an integer"),
        (lambda t: t.query_ball_point([0.0, 0.0, 0.0], -0.1), "r must be >= 0"),
        (lambda t: t.query_ball_point([0.0, 0.0, 0.0], np.nan), "r must be >= 0"),
        (lambda t: t.query_ball_point(np.zeros((2, 3)), [0.1, 0.2, 0.3]), "broadcast"),
        (lambda t: t.query_ball_tree(t, -1.0), "r must be >= 0"),
        (lambda t: t.query_ball_tree(cknn.cKDTree(np.zeros((1, 2))), 1.0), "dimensionality"),
        (lambda t: t.query_ball_tree(cKDTree(np.zeros((1, 3))), 1.0), "cknn.cKDTree"),
        (lambda t: t.query_pairs(0.1, output_type="list"), "Invalid output type"),
        (lambda t: t.query_pairs(-0.1), "r must be >= 0"),
        (lambda t: t.count_neighbors(t, [[0.1]]), "one-dimensional"),
        (lambda t: t.count_neighbors(t, [0.1, -0.1]), "r must be >= 0"),
        (lambda t: t.count_neighbors(t, [0.2, 0.1], cumulative=False), "non-decreasing"),
        (lambda t: t.count_neighbors(t, 0.1, weights=np.ones(3)), r"shape \(4,\)"),
        (lambda t: t.count_neighbors(ckdtree_small(), 0.1, weights=np.ones(4)), "both"),
        (lambda t: t.sparse_distance_matrix(t, 0.1, output_type="csr"), "Invalid output"),
        (lambda t: t.sparse_distance_matrix(t, -0.1), "max_distance must be >= 0"),
    ],
)
def test_ckdtree_bad_query_raises_value_error_and_changes_nothing(call, message):
    t = ckdtree_small()
    before = t.query(t.data, k=4)
    with pytest.raises(ValueError, match=message):
        call(t)
    for a, b in zip(t.query(t.data, k=4), before):
        np.testing.assert_array_equal(a, b)


def test_ckdtree_refuses_complex_data_with_type_error():
    with pytest.raises(TypeError, match="complex"):
        cknn.cKDTree(np.ones((3, 2)) * 1j)
    with pytest.raises(TypeError, match="complex"):
        ckdtree_small().query([1j, 0, 0])


def test_ckdtree_every_method_has_a_numpy_style_docstring():
    assert "Parameters\n    ----------\n    data : array_like" in cknn.cKDTree.__doc__
    for name in public(cknn.cKDTree) - {"__init__"}:
        doc = getattr(cknn.cKDTree, name).__doc__
        assert "\n        Parameters\n        ----------\n" in doc, name
        assert "\n        Returns\n        -------\n" in doc, name
