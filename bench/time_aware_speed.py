"""What the time-aware checks cost LQR-RRT*: ms per iteration on ``crossing`` with its keep-out
moving, and with the same keep-out frozen where it starts (time-free checks), same seeds and node
budget, interleaved so the machine's load hits both alike.

    python bench/time_aware_speed.py 3 1500     # 3 seeds, grow to 1500 nodes
"""
import sys
import time

import numpy as np
from ompl import util as ou

from ompl_lqr.planning.problem import PlanningProblem
from ompl_lqr.scene import Scene

ou.setLogLevel(ou.LOG_NONE)


def grow(scene, seed: int, nodes: int) -> float:
    pr = PlanningProblem.from_scene(scene)
    p = pr.make_planner("lqr_rrtstar", seed=seed, verify_nonlinear=False)
    pr.ss.setPlanner(p)
    pr.ss.setup()
    t0 = time.perf_counter()
    p.solve(lambda: p.n >= nodes)
    return (time.perf_counter() - t0) / p.iterations * 1e3


def main(seeds: int, nodes: int) -> None:
    import yaml
    from ompl_lqr import resources

    doc = yaml.safe_load(open(resources.scene_file("crossing")))
    moving = Scene.from_dict(doc, ".")
    del doc["obstacles"]["ellipsoids"][0]["motion"]
    still = Scene.from_dict(doc, ".")
    out = {"moving": [], "frozen": []}
    for seed in range(seeds):
        for name, scene in (("moving", moving), ("frozen", still)):
            out[name].append(grow(scene, seed, nodes))
            print(f"seed {seed} {name}: {out[name][-1]:.2f} ms/iteration", flush=True)
    m, f = np.median(out["moving"]), np.median(out["frozen"])
    print(f"median ms/iteration to {nodes} nodes: moving {m:.2f}, frozen {f:.2f}, ratio {m / f:.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3, int(sys.argv[2]) if len(sys.argv) > 2 else 1500)
