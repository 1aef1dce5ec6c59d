"""Scene families: deterministic in the seed, always valid, and shaped as documented."""
import numpy as np
import pytest

from ompl_lqr.errors import InputError
from ompl_lqr.scene.families import FAMILIES, generate, make_scene


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_seeded_valid_and_distinct(family):
    docs = [generate(family, s) for s in range(4)]
    assert generate(family, 2) == docs[2]                       # same seed, same scene
    assert len({repr(d["obstacles"]) for d in docs}) == 4       # other seeds, other scenes
    for s in range(4):
        scene = make_scene(family, s)
        k = scene.keepouts
        at_start = np.zeros(1)                                  # moving keep-outs: where they are at t = 0
        assert k.is_free(np.array(scene.start.position)[None], at_start)[0]
        assert k.is_free(np.array(scene.goal.position)[None], at_start)[0]


def test_window_is_the_only_way_through_a_wall():
    doc = generate("window_walls", 5)
    scene = make_scene("window_walls", 5)
    k = scene.keepouts
    walls = {}
    for m in doc["obstacles"]["meshes"]:
        walls.setdefault(m["name"].split("_")[0], []).append(m)
    for slabs in walls.values():
        x = slabs[0]["center"][0]
        left = next(m for m in slabs if m["name"].endswith("left"))
        top = next(m for m in slabs if m["name"].endswith("top"))
        wy = left["center"][1] + 0.5 * left["box"][1]           # window's -y edge ...
        wz = top["center"][2] - 0.5 * top["box"][2]             # ... and its +z edge
        half = 0.5 * (wz - (next(m for m in slabs if m["name"].endswith("bottom"))["center"][2]
                            + 0.5 * next(m for m in slabs if m["name"].endswith("bottom"))["box"][2]))
        centre = np.array([x, wy + half, wz - half])
        assert k.is_free(centre[None])[0]
        ys, zs = np.meshgrid(np.linspace(-1.5, 1.5, 13), np.linspace(-1.5, 1.5, 13))
        grid = np.column_stack([np.full(ys.size, x), ys.ravel(), zs.ravel()])
        away = np.max(np.abs(grid[:, 1:] - centre[1:]), axis=1) > half
        assert not k.is_free(grid[away]).any()                  # the rest of the wall is solid


def test_unknown_family():
    with pytest.raises(InputError, match="family"):
        generate("maze", 0)


@pytest.mark.parametrize("seed", range(4))
def test_the_moving_part_is_in_the_way_at_its_time(seed):
    """crossing: the part is on the straight route at the time its description gives (and off it at
    the start); drifting: the part is over the goal then, and clear of it when its drift ends."""
    import re

    for family in ("crossing", "drifting"):
        doc = generate(family, seed)
        k = make_scene(family, seed).keepouts
        start, goal = (np.array(doc[key]["position"]) for key in ("start", "goal"))
        t = float(re.search(r"t = ([0-9.]+) s", doc["description"]).group(1))
        mover = doc["obstacles"]["ellipsoids"][-1]
        end = mover["motion"]["times"][-1]
        if family == "crossing":
            route = start + np.linspace(0.0, 1.0, 400)[:, None] * (goal - start)
            assert not k.is_free(route, np.full(len(route), t)).all()
            assert k.is_free(route, np.zeros(len(route))).all()
        else:
            assert not k.is_free(goal[None], np.array([t]))[0]
            assert k.is_free(goal[None], np.array([end]))[0]


def test_bench_scenes_by_family_and_seed():
    """`ompl-lqr bench --scenes crossing:7`: the bench loads family members by ``family:seed``."""
    from ompl_lqr.bench.scenes import load_scene

    assert load_scene("crossing:7").name == make_scene("crossing", 7).name == "crossing_7"
    assert load_scene("crossing").name == "crossing"                  # the shipped scene
    with pytest.raises(InputError, match="integer seed"):
        load_scene("crossing:x")
