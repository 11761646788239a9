"""Navigation benchmark: A* vs scipy's Dijkstra and networkx, OMPL, field step cost, episodes.

The OMPL planners are timed on the lab map.

Prints tables of medians over several runs. The machine is shared and noisy: treat the
figures as order-of-magnitude, and compare rows measured in the same invocation.

    .venv/bin/python scripts/bench_navigation.py            # algorithms only (~1 min)
    .venv/bin/python scripts/bench_navigation.py --astar-only --reps 9   # the A* table only
    .venv/bin/python scripts/bench_navigation.py --episodes # plus one MuJoCo episode per mode
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from fiasco_sim.navigation.astar import SQRT2, astar, octile
from fiasco_sim.navigation.occupancy import OccupancyGrid
from fiasco_sim.navigation.ompl_planner import PLANNERS, OMPLPlanner, seed_ompl
from fiasco_sim.navigation.potential_field import item_force, obstacle_force


def timed(fn, reps: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def benchmark_grid(n: int, rng: np.random.Generator) -> np.ndarray:
    """Random 25 % clutter plus walls with gaps, so the search has to work; corners kept free."""
    blocked = rng.random((n, n)) < 0.25
    for k in range(1, 5):
        x = k * n // 5
        blocked[x, :] = True
        gap = int(rng.integers(0, n - 3)) if k % 2 else n - 3
        blocked[x, gap : gap + 3] = False
    blocked[:3, :3] = False
    blocked[-3:, -3:] = False
    return blocked


def networkx_graph(blocked: np.ndarray):
    import networkx as nx

    g = nx.Graph()
    nx_, ny = blocked.shape
    free = ~blocked
    for x in range(nx_):
        for y in range(ny):
            if not free[x, y]:
                continue
            for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
                u, v = x + dx, y + dy
                if 0 <= u < nx_ and 0 <= v < ny and free[u, v]:
                    if dx and dy and not (free[x + dx, y] and free[x, y + dy]):
                        continue
                    g.add_edge((x, y), (u, v), weight=SQRT2 if dx and dy else 1.0)
    return g


def scipy_graph(blocked: np.ndarray):
    """CSR graph of the same move rules (8-connected, no corner cutting, costs 1 and √2)."""
    from scipy.sparse import coo_matrix

    nx_, ny = blocked.shape
    idx = np.arange(nx_ * ny).reshape(nx_, ny)
    free = ~blocked
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        sx, tx = slice(0, nx_ - dx), slice(dx, nx_)
        sy, ty = slice(max(0, -dy), ny - max(0, dy)), slice(max(0, dy), ny - max(0, -dy))
        ok = free[sx, sy] & free[tx, ty]
        if dx and dy:
            ok &= free[tx, sy] & free[sx, ty]
        rows.append(idx[sx, sy][ok])
        cols.append(idx[tx, ty][ok])
        w.append(np.full(int(ok.sum()), SQRT2 if dx and dy else 1.0))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    return coo_matrix(
        (np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
        shape=(nx_ * ny, nx_ * ny),
    ).tocsr()


def bench_astar(reps: int) -> None:
    import networkx as nx
    from scipy.sparse.csgraph import dijkstra

    print(
        "\n## A* (tcod, exact) vs scipy Dijkstra from the start to every cell (graph prebuilt) "
        "and networkx A*"
    )
    print(
        "(start (0,0) -> goal (n-1,n-1); 25% clutter + 4 walls with gaps; "
        "1500x1500: 25% clutter only)"
    )
    print(
        f"{'grid':>9} {'A* (s)':>8} {'Dijkstra (s)':>13} {'A*/Dijkstra':>12} "
        f"{'graph build (s)':>16} "
        f"{'networkx (s)':>13} {'cost':>9} {'scipy cost':>11} {'nx cost':>9} {'reached':>8}"
    )
    rng = np.random.default_rng(0)
    for n in (100, 400, 1500):
        if n <= 400:
            blocked = benchmark_grid(n, rng)
        else:
            blocked = np.random.default_rng(1).random((n, n)) < 0.25
            blocked[:3, :3] = blocked[-3:, -3:] = False
        goal = (n - 1, n - 1)
        k = reps if n <= 400 else max(1, min(reps, 3))
        t_ours, res = timed(lambda b=blocked, goal=goal: astar(b, (0, 0), goal), k)
        t_build, graph = timed(lambda b=blocked: scipy_graph(b), max(1, k // 2))
        t_dij, dist = timed(lambda g=graph: dijkstra(g, indices=0), k)
        sp_cost = float(dist[n * n - 1])
        cost = res.cost if res is not None else float("inf")
        t_nx, nx_cost = float("nan"), float("nan")
        if n <= 400:
            g = networkx_graph(blocked)

            def h(a, b):
                return float(octile(np.array(a[0] - b[0]), np.array(a[1] - b[1])))

            t_nx, nx_path = timed(
                lambda g=g, goal=goal: nx.astar_path(g, (0, 0), goal, heuristic=h, weight="weight"),
                max(1, reps // 2),
            )
            nx_cost = sum(
                g.edges[a, b]["weight"] for a, b in zip(nx_path[:-1], nx_path[1:], strict=True)
            )
        print(
            f"{n:>4}x{n:<4} {t_ours:>8.4f} {t_dij:>13.4f} {t_ours / t_dij:>12.2f} "
            f"{t_build:>16.4f} "
            f"{t_nx:>13.4f} {cost:>9.2f} {sp_cost:>11.2f} {nx_cost:>9.2f} "
            f"{res.expanded if res else 0:>8}"
        )
    print(
        "(A*: tcod's C pathfinder per call, graph masks included; reached = cells given a distance)"
    )
    bench_astar_store(reps)


def bench_astar_store(reps: int, n_goals: int = 10) -> None:
    """A* on the store's prior-map grid (what escape plans and planned legs search)."""
    from scipy import ndimage
    from scipy.sparse.csgraph import dijkstra

    from fiasco_sim.navigation.prior_map import PriorMap
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    task = load_task("store_procedural")
    scene = build_scene(task.world, seed=0)
    prior = PriorMap(list(scene.walls) + list(scene.furniture), bounds=scene.bounds)
    print(
        f"\n## A* on the store_procedural prior grid (0.4 m inflation): start (0, 0) -> "
        f"{n_goals} seeded reachable cells; medians"
    )
    print(
        f"{'cells':>6} {'grid':>9} {'A* (s)':>8} {'Dijkstra (s)':>13} {'A*/Dijkstra':>12} "
        f"{'median cost':>12}"
    )
    rng = np.random.default_rng(0)
    for cell in (0.1, 0.05):
        grid = prior.grid(cell, 0.4)
        start = tuple(int(v) for v in grid.world_to_cell(np.array([[0.0, 0.0]]))[0])
        labels, _ = ndimage.label(~grid.blocked)
        reachable = np.argwhere(labels == labels[start])
        goals = [
            tuple(int(v) for v in reachable[j]) for j in rng.integers(len(reachable), size=n_goals)
        ]
        times, costs = [], []
        for goal in goals:
            t, res = timed(lambda b=grid.blocked, s=start, goal=goal: astar(b, s, goal), reps)
            times.append(t)
            costs.append(res.cost)
        nx_, ny = grid.blocked.shape
        graph = scipy_graph(grid.blocked)
        source = start[0] * ny + start[1]
        t_dij, _ = timed(lambda g=graph, i=source: dijkstra(g, indices=i), reps)
        t_ours = statistics.median(times)
        print(
            f"{cell:>6} {nx_:>4}x{ny:<4} {t_ours:>8.4f} {t_dij:>13.4f} {t_ours / t_dij:>12.2f} "
            f"{statistics.median(costs):>12.1f}"
        )


def lab_grid(
    cell: float = 0.05, radius: float = 0.4
) -> tuple[OccupancyGrid, list[tuple[float, float]]]:
    """The lab layout's walls and 8 cloth-covered tables (world.layouts.lab_plan), inflated."""
    from fiasco_sim.world.layouts import lab_plan

    plan = lab_plan(8, cloth=True)
    boxes = [
        (b.center[0], b.center[1], b.half[0], b.half[1], b.yaw) for b in plan.walls + plan.furniture
    ]
    xmin, ymin, xmax, ymax = plan.bounds
    grid = OccupancyGrid.from_boxes(boxes, (xmin, ymin, xmax, ymax), cell, robot_radius=radius)
    rng = np.random.default_rng(1)
    cx, cy = grid.cell_centers()
    free = np.flatnonzero(~grid.blocked)
    pts = np.stack([cx.ravel()[free], cy.ravel()[free]], axis=-1)
    queries = []
    while len(queries) < 10:
        a, b = pts[rng.integers(len(pts), size=2)]
        if np.hypot(*(a - b)) >= 5.0:
            queries.append((tuple(a), tuple(b)))
    return grid, queries


def bench_ompl(reps: int) -> None:
    print(
        "\n## OMPL on the lab map (9 m x 7 m, 8 tables, 5 cm cells, inflated 0.4 m); "
        "time budget 1 s"
    )
    print(
        f"{'planner':>11} {'median solve (ms)':>18} {'p90 (ms)':>9} {'solved':>7} "
        f"{'median length (m)':>18}"
    )
    seed_ompl(0)
    grid, queries = lab_grid()
    for name in PLANNERS:
        budget = 1.0 if name == "rrtconnect" else 0.25
        planner = OMPLPlanner(grid, name, time_budget=budget)
        times, lengths, solved, total = [], [], 0, 0
        for _ in range(reps):
            for s, g in queries:
                total += 1
                t0 = time.perf_counter()
                res = planner.plan(s, g)
                times.append(time.perf_counter() - t0)
                if res is not None:
                    solved += 1
                    lengths.append(res.length)
        p90 = float(np.percentile(times, 90))
        print(
            f"{name:>11} {1e3 * statistics.median(times):>18.1f} {1e3 * p90:>9.1f} "
            f"{solved:>3}/{total:<3} "
            f"{statistics.median(lengths) if lengths else float('nan'):>18.2f}"
        )
    print(
        "(rrtstar / prmstar are anytime planners: they use their whole budget, 0.25 s here, "
        "to improve the path)"
    )


def bench_field(reps: int) -> None:
    print("\n## Potential-field step (120 item sources + 60-beam obstacle repulsion)")
    rng = np.random.default_rng(0)
    items = rng.uniform(-10, 10, (120, 2))
    values = rng.choice([-20.0, -10.0, 5.0], 120)
    angles = np.linspace(-math.pi, math.pi, 60, endpoint=False)
    d = rng.uniform(0.2, 8.0, 60)
    pos = np.array([0.1, 0.2])

    def step():
        for _ in range(1000):
            item_force(pos, items, values, 6.0)
            obstacle_force(0.3, d, angles, 4.0, 0.45, 0.3)

    t, _ = timed(step, reps)
    print(f"median force computation: {1e3 * t / 1000:.4f} ms  (target <= 0.2 ms)")

    from fiasco_sim.navigation import NavigationConfig, Observation, PriorMap, make_navigator
    from fiasco_sim.world.layouts import lab_plan

    plan = lab_plan(8, cloth=True)
    xmin, ymin, xmax, ymax = plan.bounds
    for prior in (None, PriorMap(plan.walls + plan.furniture, bounds=(xmin, ymin, xmax, ymax))):
        nav = make_navigator(NavigationConfig(), np.random.default_rng(0), prior_map=prior)
        nav.set_ordering(list(range(81)))
        obs = Observation(0.0, np.zeros(3), d, angles, items, rng.integers(0, 81, 120))

        def nav_steps(nav=nav, obs=obs):
            for k in range(300):
                obs.time = 0.05 * k
                nav.step(obs)

        t, _ = timed(nav_steps, reps)
        what = "no prior map" if prior is None else f"lab prior map, {len(prior)} boxes"
        print(f"median full Navigator.step (field mode, {what}): {1e3 * t / 300:.4f} ms")


def bench_episodes(task_name: str, n_targets: int, drift: float) -> None:
    """One navigation-only episode per mode: the same seeded sequence of container targets."""
    import dataclasses

    from tqdm import tqdm

    from fiasco_sim.navigation.episode import navigate_to
    from fiasco_sim.navigation.prior_map import PriorMap
    from fiasco_sim.navigation.registry import make_navigator
    from fiasco_sim.sim.robot_sim import RobotSim
    from fiasco_sim.task import load_task
    from fiasco_sim.world import build_scene

    task = load_task(task_name)
    scene = build_scene(task.world, seed=0)
    prior = PriorMap(list(scene.walls) + list(scene.furniture), bounds=scene.bounds)
    rng = np.random.default_rng(0)
    targets = rng.choice(
        len(scene.containers), size=min(n_targets, len(scene.containers)), replace=False
    )
    d_far = 20.0 if task.world.layout == "store" else task.navigation.d_far
    print(
        f"\n## Navigation-only episode on {task_name}: {len(targets)} containers (seeded), "
        f"drift {drift}, d_far {d_far} m, 150 s limit per target"
    )
    print(
        f"{'mode':>16} {'reached':>8} {'sim time (s)':>13} {'distance (m)':>13} {'collisions':>11} "
        f"{'escapes':>8} {'plans':>6} {'wall (s)':>9}"
    )
    sim_cfg = dataclasses.replace(
        task.sim, odometry_translation_noise=drift, odometry_heading_noise=drift
    )
    for mode in ("potential_field", "astar", "ompl", "hybrid"):
        cfg = dataclasses.replace(task.navigation, mode=mode, d_far=d_far)
        t0 = time.perf_counter()
        with RobotSim(scene, sim_cfg, seed=0) as sim:
            nav = make_navigator(cfg, np.random.default_rng(0), prior_map=prior)
            nav.reset(sim.odometry_pose(), sim.time)
            outs = []
            for k in tqdm(targets, desc=mode, leave=False):
                c = scene.containers[int(k)]
                nav.forces = {c.fine_id: -20.0}
                outs.append(navigate_to(sim, nav, c.id, c.position[:2], c.fine_id, max_time=150.0))
        wall = time.perf_counter() - t0
        reached = sum(o.reached and o.believed_arrival for o in outs)
        print(
            f"{mode:>16} {reached:>4}/{len(outs):<3} {sum(o.time for o in outs):>13.1f} "
            f"{sum(o.distance_driven for o in outs):>13.1f} {sum(o.collisions for o in outs):>11} "
            f"{sum(o.escapes for o in outs):>8} {sum(o.plans for o in outs):>6} {wall:>9.1f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=5, help="repetitions per measurement (median)")
    parser.add_argument("--astar-only", action="store_true", help="run only the A* table")
    parser.add_argument(
        "--episodes", action="store_true", help="also run one MuJoCo episode per navigation mode"
    )
    parser.add_argument("--task", default="lab_procedural", help="task for --episodes")
    parser.add_argument("--targets", type=int, default=10, help="targets per episode")
    parser.add_argument(
        "--drift",
        type=float,
        default=0.0,
        help="odometry translation and heading noise (per sqrt(m)) for --episodes",
    )
    args = parser.parse_args(argv)
    bench_astar(args.reps)
    if args.astar_only:
        return 0
    bench_ompl(args.reps)
    bench_field(args.reps)
    if args.episodes:
        bench_episodes(args.task, args.targets, args.drift)
    return 0


if __name__ == "__main__":
    sys.exit(main())
