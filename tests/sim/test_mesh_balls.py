"""The shortcuts of the mesh pass give the grid's answers: a resting mass's ball lists every triangle within it,
a path inside the ball crosses what the grid says it crosses, and the pass on threads gives one thread's bytes."""
from __future__ import annotations

import numba
import numpy as np
import pytest
import trimesh

from sim import Simulator, build_model
from sim.kernels.mesh_query import NEAR, TIE, first_crossing, gather_near, grid_arrays, listed_crossing
from sim.mesh_grid import build_mesh, mesh_args


def bumpy_rock(subdivisions: int = 4, seed: int = 0):
    """A closed, non-convex icosphere of radius about 0.3 about (0.5, 0.3, 0.5), bumped along its normals."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.3)
    rng = np.random.default_rng(seed)
    vertices = np.asarray(sphere.vertices)
    vertices = vertices * (1.0 + 0.08 * np.sin(7 * vertices[:, [0]] / 0.3) * np.cos(5 * vertices[:, [2]] / 0.3)
                           + rng.normal(0.0, 0.004, (len(vertices), 1)))
    return vertices + [0.5, 0.3, 0.5], np.asarray(sphere.faces)


@pytest.fixture(scope="module")
def rock_args():
    vertices, triangles = bumpy_rock()
    mesh = build_mesh(vertices, triangles, 0.3)
    return mesh, mesh_args([mesh], 1)


def drape_over_rock(make_scene, points: int):
    """The model of a points x points test cloth (no self-collision) dropped on a smaller bumpy rock."""
    vertices, triangles = bumpy_rock(subdivisions=3)
    scene = make_scene(cloth={"num_width_points": points, "num_height_points": points},
                       simulation={"self_collision": False})
    return build_model(dict(scene, mesh=[{"file": "(arrays)", "friction": 0.3}]), None, [(vertices, triangles)])


def surface_points(mesh, count, spread, seed):
    """Points within about `spread` of the surface, on both sides."""
    rng = np.random.default_rng(seed)
    points, _ = trimesh.sample.sample_surface(trimesh.Trimesh(mesh.vertices, mesh.sorted_triangles), count,
                                              seed=seed)
    return points + rng.normal(0.0, spread, points.shape)


def distances_to_every_triangle(mesh, point):
    corners = mesh.vertices[mesh.sorted_triangles]
    closest = trimesh.triangles.closest_point(corners, np.repeat(point[None], len(corners), axis=0))
    return np.linalg.norm(closest - point, axis=1)


def test_a_ball_lists_every_triangle_that_comes_within_it(rock_args):
    mesh, args = rock_args
    g = grid_arrays(args)
    row, dist = np.zeros(NEAR, dtype=np.int64), np.empty(NEAR)
    balls = 0
    for p in surface_points(mesh, 60, 0.3 * mesh.cell, seed=1):
        count, radius = gather_near(g, 0, p[0], p[1], p[2], row, dist)
        assert 0 <= count <= NEAR
        if radius <= 0.0:
            continue
        balls += 1
        within = set(np.flatnonzero(distances_to_every_triangle(mesh, p) < radius).tolist())
        assert within <= set(row[:count].tolist())  # brute force over all the mesh's triangles
        assert radius <= 0.5 * mesh.cell
    assert balls >= 50  # nearly every point near the surface gets a ball


def test_a_path_inside_a_ball_crosses_what_the_grid_says(rock_args):
    mesh, args = rock_args
    g = grid_arrays(args)
    rng = np.random.default_rng(2)
    near = np.zeros((1, 1, NEAR), dtype=np.int64)
    dist = np.empty(NEAR)
    compared = crossed = 0
    for p in surface_points(mesh, 80, 0.2 * mesh.cell, seed=3):
        count, radius = gather_near(g, 0, p[0], p[1], p[2], near[0, 0], dist)
        if radius <= 0.0:
            continue
        for _ in range(20):
            ends = []
            while len(ends) < 2:  # uniform in the ball, its edge included: the hardest case
                q = p + rng.uniform(-radius, radius, 3)
                if np.linalg.norm(q - p) < radius * (1 - 1e-9):
                    ends.append(q)
            s, x = ends
            listed = listed_crossing(args.tri, near, count, 0, 0, *s, *x)
            if listed[0] == TIE:
                continue
            grid = first_crossing(g, 0, *s, *x)
            assert listed[:2] == grid[:2]
            compared += 1
            crossed += listed[0] >= 0
    assert compared > 1000 and crossed > 100  # many paths, a good share through the surface


def test_the_mesh_pass_on_threads_gives_one_threads_bytes(make_scene):
    model = drape_over_rock(make_scene, 32)
    threads = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)  # every core, even in a test worker given one
    try:
        one, many = Simulator(model, parallel=False), Simulator(model, parallel=True)
        assert many.integrator.chunks > 1 or numba.config.NUMBA_NUM_THREADS == 1
        # more chunks than threads: more shares than the pass has scratch rows (one a thread), which it caps
        crowded = Simulator(model, parallel=True, chunks=2 * numba.config.NUMBA_NUM_THREADS + 1)
        contacts = 0
        for _ in range(60):
            one.advance(model.substeps)
            many.advance(model.substeps)
            crowded.advance(model.substeps)
            assert one.state.positions.tobytes() == many.state.positions.tobytes()
            assert one.state.positions.tobytes() == crowded.state.positions.tobytes()
            contacts += one.integrator.counters[1]
    finally:
        numba.set_num_threads(threads)
    assert contacts > 0


def reading_the_grid(simulator):
    """The simulator's mesh pass knowing no corner distance and no empty ring: no path is answered from them
    (distance_bound), and a query's clearance is not grown."""
    corrections = simulator.integrator.corrections
    meshes = corrections.args.colliders.meshes
    unknown = meshes._replace(corner_dist=np.full_like(meshes.corner_dist, -np.inf),
                              cell_empty=np.zeros_like(meshes.cell_empty))
    corrections.args = corrections.args._replace(colliders=corrections.args.colliders._replace(meshes=unknown))
    return unknown


def test_the_balls_change_no_bit_of_the_drape(make_scene):
    """A drape that erases every ball before each substep and knows no corner distance nor empty ring (so
    that every pass reads the grid) against one that keeps them: the same bytes at every substep, while the shortcuts are taken
    (inner balls, marked clear and listing balls, paths answered from the corners) and the cloth rests and
    slides on the rock."""
    model = drape_over_rock(make_scene, 24)
    kept, erased, plain = (Simulator(model, parallel=False) for _ in range(3))
    balls = reading_the_grid(erased)
    plain_balls = reading_the_grid(plain)  # keeps its balls, but knows no corner distance nor empty ring
    mesh = kept.integrator.corrections.args.colliders.meshes
    inner_used = marked = marked_lists = 0
    room, plain_room = 0.0, 0.0  # the clear balls' radii, summed over the substeps
    for _ in range(60 * model.substeps):  # the cloth meets the rock at frame 33, then slides down it
        balls.clear[..., 3] = -1.0
        balls.inner[..., 3] = -1.0
        for simulator in (kept, erased, plain):
            simulator.advance(1)
        assert kept.state.positions.tobytes() == erased.state.positions.tobytes()
        assert kept.state.positions.tobytes() == plain.state.positions.tobytes()
        room += mesh.clear[..., 3][mesh.near_count >= -1].clip(0.0).sum()
        plain_room += plain_balls.clear[..., 3][plain_balls.near_count >= -1].clip(0.0).sum()
        inner_used += int((mesh.inner[..., 3] > 0.0).sum())
        marked += int(((mesh.near_count == -1) & (mesh.clear[..., 3] > 0.0)).sum())
        marked_lists += int(((mesh.near_count < -1) & (mesh.clear[..., 3] > 0.0)).sum())
    assert inner_used > 1000 and marked > 1000 and marked_lists > 1000
    assert room > 1.2 * plain_room  # the corners and rings make larger clear balls


def test_a_marked_ball_reaches_no_inside_cell(make_scene):
    """Every marked ball of a drape (clear or listing, near_count < 0) against reaches_inside: the masses in
    it, and in the inner balls of a listing one, skip the cell-state read."""
    from sim.kernels.mesh_collisions import reaches_inside
    model = drape_over_rock(make_scene, 24)
    simulator = Simulator(model, parallel=False)
    args = simulator.integrator.corrections.args.colliders.meshes
    g = grid_arrays(args)
    checked = 0
    for _ in range(8):
        simulator.advance(7 * model.substeps)
        for i in np.flatnonzero((args.near_count[0] < 0) & (args.clear[0, :, 3] > 0.0)):
            centre, radius = args.clear[0, i, :3], args.clear[0, i, 3]
            assert not reaches_inside(args.cell_state, g, 0, *centre, radius + args.margin[0])
            checked += args.near_count[0, i] < -1
    assert checked > 50  # listing balls among them


def test_an_inner_ball_holds_no_point_of_the_mesh(make_scene):
    model = drape_over_rock(make_scene, 24)
    simulator = Simulator(model, parallel=False)
    simulator.advance(55 * model.substeps)
    args = simulator.integrator.corrections.args.colliders.meshes
    balls = np.flatnonzero(args.inner[0, :, 3] > 0.0)
    assert len(balls) > 20
    mesh = model.meshes[0]
    for i in balls:
        centre, radius = args.inner[0, i, :3], args.inner[0, i, 3]
        assert distances_to_every_triangle(mesh, centre).min() > radius  # brute force over every triangle


def test_a_ball_that_reaches_no_inside_cell_has_no_point_there(rock_args):
    """reaches_inside, which lets a marked ball skip the cell-state read, against the cell of many points of
    each ball (its edge included)."""
    from sim.kernels.mesh_collisions import INSIDE, _cell_state, reaches_inside
    mesh, args = rock_args
    g = grid_arrays(args)
    rng = np.random.default_rng(4)
    inside = outside = 0
    for centre in surface_points(mesh, 300, 1.5 * mesh.cell, seed=5):
        radius = rng.uniform(0.05, 1.5) * mesh.cell
        directions = rng.normal(size=(64, 3))
        reach = np.concatenate([rng.uniform(0, 1, 48), np.ones(16)])[:, None] * radius  # 16 on the edge
        points = centre + directions / np.linalg.norm(directions, axis=1)[:, None] * reach
        states = [_cell_state(args.cell_state, g, 0, *p) for p in points]
        if reaches_inside(args.cell_state, g, 0, *centre, radius):
            inside += 1
        else:
            outside += 1
            assert INSIDE not in states
    assert inside > 20 and outside > 20  # both answers, many times


def test_a_queries_clearance_holds_no_point_of_the_mesh(rock_args):
    """The clearance a query leaves (grown over the empty cells about those it read, far from the surface)
    against the distance to every triangle, from points on both sides of the surface out to several cells."""
    mesh, args = rock_args
    g = grid_arrays(args)
    rng = np.random.default_rng(6)
    grown = 0
    for end in surface_points(mesh, 400, 3.0 * mesh.cell, seed=7):
        start = end + rng.normal(0.0, 0.05 * mesh.cell, 3)
        t, _, clearance = first_crossing(g, 0, *start, *end)
        if t >= 0 or clearance <= 0.0:
            continue
        assert distances_to_every_triangle(mesh, end).min() > clearance  # brute force over every triangle
        grown += clearance > mesh.cell  # beyond the cells read: only the empty rings allow that
    assert grown > 20


def test_empty_rings_are_the_chessboard_distance_to_an_occupied_cell():
    from sim.mesh_grid import empty_rings
    rng = np.random.default_rng(8)
    for share in (0.0, 0.002, 0.02, 0.2):
        dims = rng.integers(1, 12, 3)
        occupied = rng.random(int(np.prod(dims))) < share
        cells = np.stack(np.unravel_index(np.arange(occupied.size), dims[::-1]), axis=1)[:, ::-1]  # (i, j, k)
        want = np.full(occupied.size, 127)
        if occupied.any():  # brute force: against every occupied cell
            want = np.minimum(np.abs(cells[:, None] - cells[occupied][None]).max(axis=2).min(axis=1), 127)
        assert np.array_equal(empty_rings(occupied, dims), want)


def test_a_ball_over_many_cells_is_not_marked(rock_args):
    """reaches_inside answers True, unread, for a box of more than MARK_CELLS cells: a ball grown over many
    empty rings is not worth the reads (it stays unmarked, and its masses read their cell state)."""
    from sim.kernels.mesh_collisions import MARK_CELLS, reaches_inside
    mesh, args = rock_args
    corner = mesh.lo + 0.5 * mesh.cell  # an OUTSIDE cell of the empty layer about the mesh: no INSIDE near
    g = grid_arrays(args)
    assert not reaches_inside(args.cell_state, g, 0, *corner, 0.4 * mesh.cell)
    assert reaches_inside(args.cell_state, g, 0, *corner, MARK_CELLS ** (1 / 3) * mesh.cell)


def test_a_corner_distance_bound_holds_no_point_of_the_mesh(rock_args):
    """distance_bound against the distance to every triangle, from points on both sides of the surface out
    to a few cells: never above it, and within a factor of a few of it away from the surface (where it
    answers the paths of hovering masses without reading the grid)."""
    from sim.kernels.mesh_query import distance_bound
    mesh, args = rock_args
    g = grid_arrays(args)
    ratios = []
    for point in surface_points(mesh, 400, 1.5 * mesh.cell, seed=9):
        bound, true = distance_bound(g, 0, *point), distances_to_every_triangle(mesh, point).min()
        assert bound < true
        if true > 0.3 * mesh.cell:
            ratios.append(bound / true)
    assert len(ratios) > 100 and np.median(ratios) > 0.25
    assert distance_bound(g, 0, *(mesh.lo - 1.0)) < 0.0  # off the grid: no bound


def test_corner_distances_against_brute_force(rock_args):
    """Each corner's distance, capped at a cell, is the brute-force distance to the nearest triangle (a few
    hundred corners, near the surface and away from it)."""
    mesh, _ = rock_args
    nx, ny, nz = mesh.dims
    rng = np.random.default_rng(10)
    near = 0
    for index in rng.integers(0, mesh.corner_dist.size, 300):
        i, j, k = index % (nx + 1), (index // (nx + 1)) % (ny + 1), index // ((nx + 1) * (ny + 1))
        corner = mesh.lo + np.array([i, j, k]) * mesh.cell
        want = min(distances_to_every_triangle(mesh, corner).min(), mesh.cell)
        assert mesh.corner_dist[index] <= want and mesh.corner_dist[index] > want - 1e-6 * mesh.cell
        near += want < mesh.cell
    assert near > 20
