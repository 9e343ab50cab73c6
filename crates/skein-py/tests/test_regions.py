"""skein.iris and skein.mvie: the CLI's regions bit for bit, obstacle-free, every seed inside,
3-D and 4-D, boxes, vertex sets and Drake-style objects."""

import numpy as np
import pytest
import skein

from conftest import cli_regions, load_scene

SCENE_NAMES = ["box6_3d", "box50_3d", "box6_4d", "box50_4d"]


def grow_scene(scene, k, **kw):
    obstacles = [skein.Box(o["min"], o["max"]) for o in scene["obstacles"]]
    domain = skein.Box(scene["domain"]["min"], scene["domain"]["max"])
    return skein.iris(obstacles, scene["seed_points"][k], domain, **kw)


def test_a_region_beside_a_pillar():
    room = skein.Box([0, 0, 0], [4, 4, 2])
    pillar = skein.Box([1.8, 1.8, 0], [2.2, 2.2, 2])
    r = skein.iris([pillar], [1.0, 2.0, 1.0], room)
    assert r.contains([1.0, 2.0, 1.0])
    assert not r.contains([2.0, 2.0, 1.0]), "the pillar is outside"
    assert r.A.shape == (r.b.size, 3) and r.C.shape == (3, 3) and r.d.shape == (3,)
    assert r.volume > 1.0 and r.iterations >= 1 and r.faces_raw == r.b.size
    assert r.ellipsoid.contains(r.d)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_regions_are_the_clis_bit_for_bit(cli, name):
    scene = load_scene(name)
    expected = cli_regions(cli, name)
    assert len(expected) == len(scene["seed_points"])
    for k, want in enumerate(expected):
        r = grow_scene(scene, k, remove_redundant=True)
        assert r.A.tolist() == want["A"], f"seed {k}: faces"
        assert r.b.tolist() == want["b"], f"seed {k}: offsets"
        assert r.C.tolist() == want["ellipsoid_l"] and r.d.tolist() == want["ellipsoid_d"]
        assert r.volume == want["ellipsoid_volume"] and r.iterations == want["iterations"]
        assert r.faces_raw == want["faces_raw"]


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_regions_hold_their_seed_and_no_obstacle(name):
    scene = load_scene(name)
    rng = np.random.default_rng(7)
    lo = np.array([o["min"] for o in scene["obstacles"]])
    hi = np.array([o["max"] for o in scene["obstacles"]])
    for k, seed in enumerate(scene["seed_points"]):
        r = grow_scene(scene, k)
        assert r.contains(seed), f"seed {k}"
        # Points of the inscribed ellipsoid (inside the region) are never strictly inside an
        # obstacle; the region's faces are the domain's plus separating planes.
        u = rng.normal(size=(4000, r.dim))
        u *= (rng.random((4000, 1)) ** (1 / r.dim)) / np.linalg.norm(u, axis=1, keepdims=True)
        pts = u @ r.C.T + r.d
        assert np.all(pts @ r.A.T <= r.b + 1e-9), "the ellipsoid lies in the region"
        inside = np.all((pts[:, None, :] > lo[None] + 1e-9) & (pts[:, None, :] < hi[None] - 1e-9), axis=2)
        assert not inside.any(), f"seed {k}: a point of the region is inside an obstacle"


def test_several_seeds_all_stay_inside():
    room = skein.Box([0, 0, 0], [6, 4, 2])
    wall = skein.Box([2.9, 0, 0], [3.1, 2.5, 2])
    seeds = np.array([[1.0, 3.0, 1.0], [5.0, 3.0, 1.0]])
    r = skein.iris([wall], seeds, room)
    assert all(r.contains(s) for s in seeds)
    assert not r.contains([3.0, 1.0, 1.0])


def test_vertex_sets_and_drake_style_objects_give_the_same_region():
    tetra = np.array([[2.0, 1.0, 0.0], [3.0, 1.0, 0.0], [2.5, 2.0, 0.0], [2.5, 1.5, 2.0]])
    room = skein.Box([0, 0, 0], [4, 3, 2])

    class VPolytope:  # Drake's convention: one column per vertex
        def vertices(self):
            return tetra.T

    class HPolyhedron:
        def A(self):
            return room.halfspaces()[0]

        def b(self):
            return room.halfspaces()[1]

    a = skein.iris([tetra], [1.0, 1.5, 1.0], room)
    b = skein.iris([VPolytope()], [1.0, 1.5, 1.0], HPolyhedron())
    c = skein.iris([tetra], [1.0, 1.5, 1.0], ([0, 0, 0], [4, 3, 2]))
    assert a.A.tolist() == b.A.tolist() == c.A.tolist() and a.b.tolist() == b.b.tolist() == c.b.tolist()
    assert not a.contains(tetra.mean(axis=0))


def test_a_position_time_region_avoids_a_moving_box():
    # A box moving along +x at 0.5 m/s over 2 s: its vertices at t = 0 and t = 2 (4-D hull).
    lo, hi = np.array([2.0, 1.0, 0.0]), np.array([2.5, 1.5, 2.0])
    corners = skein.Box(lo, hi).vertices()
    moving = np.vstack([np.hstack([corners, np.zeros((8, 1))]), np.hstack([corners + [1.0, 0, 0], np.full((8, 1), 2.0)])])
    domain = skein.Box([0, 0, 0, 0], [5, 3, 2, 2])
    r = skein.iris([moving], [1.0, 1.25, 1.0, 0.0], domain)
    assert r.dim == 4 and r.contains([1.0, 1.25, 1.0, 0.0])
    assert not r.contains([2.75, 1.25, 1.0, 1.0]), "where the box is at t = 1"
    r4 = skein.iris([skein.Box([2.0, 1.0, 0.0, 0.0], [2.5, 1.5, 2.0, 2.0])], [1.0, 1.25, 1.0, 1.0], domain)
    assert r4.contains([1.0, 1.25, 1.0, 1.0]) and not r4.contains([2.25, 1.25, 1.0, 1.0])


def test_mvie_of_boxes_is_exact():
    a, b = skein.Box([0, 0, 0], [2, 1, 1]).halfspaces()
    e = skein.mvie(a, b)
    assert abs(e.volume - 4 / 3 * np.pi * 0.25) < 1e-4 * e.volume
    assert np.allclose(e.d, [1.0, 0.5, 0.5], atol=1e-5)
    a4, b4 = skein.Box([0, 0, 0, 0], [2, 2, 2, 2]).halfspaces()
    e4 = skein.mvie(a4, b4)
    assert abs(e4.volume - np.pi**2 / 2) < 1e-4 * e4.volume, "the unit 4-ball"
    r = skein.iris([], [1.0, 0.5, 0.5], skein.Box([0, 0, 0], [2, 1, 1]))
    assert abs(r.volume - e.volume) < 1e-4 * e.volume
