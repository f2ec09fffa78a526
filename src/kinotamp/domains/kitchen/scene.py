"""Kitchen scenes for the KUKA iiwa: six food boxes among twelve grey distractors, a red sink and
a blue stove on a table whose top is z = 0, as in the paper's Fig. 3 and layouts."""

from __future__ import annotations

import numpy as np

from kinotamp.domains.kitchen.generator import KitchenInstance
from kinotamp.world.scene import Box, Camera, Region, Scene

__all__ = ["FOOD_SIZE", "SLOTS", "build_scene"]

FOOD_SIZE = (0.06, 0.06, 0.10)  # the paper's food boxes
TABLE = Box("table", size=(1.2, 1.5, 0.05), pos=(0.2, 0.0, -0.025))
# The paper's six food positions: two rows of three on either side of the robot.
SLOTS = tuple((x, y) for y in (0.5, -0.5) for x in (-0.15, 0.0, 0.15))
SINK = Region("mysink", center=(0.55, 0.25), size=(0.24, 0.24), rgba=(0.85, 0.15, 0.15, 1))
STOVE = Region("mystove", center=(0.55, -0.25), size=(0.24, 0.24), rgba=(0.15, 0.25, 0.85, 1))
DISTRACTOR = (0.05, 0.05, 0.08)
# Where putdown_table places a food (binding.toml's actions.putdown_table.area), kept free of clutter.
TABLE_AREA = ((0.45, 0.0), (0.1, 0.085))

FOOD_RGBA = {
    "radish": (0.9, 0.3, 0.6, 1),
    "egg": (0.96, 0.94, 0.82, 1),
    "bacon": (0.6, 0.22, 0.14, 1),
    "chicken": (0.95, 0.78, 0.3, 1),
    "celery": (0.45, 0.8, 0.3, 1),
    "apple": (1.0, 0.5, 0.05, 1),
}

CAMERAS = (
    Camera("front", pos=(1.6, 0.0, 1.1), lookat=(0.2, 0.0, 0.05)),
    Camera("top", pos=(0.2, 0.0, 2.3), lookat=(0.2, 0.0, 0.0), fovy=45),
    Camera("left", pos=(0.2, 1.6, 1.1), lookat=(0.2, 0.0, 0.05)),
    Camera("right", pos=(0.2, -1.6, 1.1), lookat=(0.2, 0.0, 0.05)),
)


def _distractors() -> tuple[Box, ...]:
    """Twelve fixed grey blocks beside and behind the food rows."""
    out = []
    i = 0
    for y_row in (0.5, -0.5):
        sign = 1 if y_row > 0 else -1
        for x in (-0.225, -0.075, 0.075, 0.225):
            out.append(
                Box(f"distractor{i}", DISTRACTOR, (x, y_row, DISTRACTOR[2] / 2), rgba=(0.45, 0.45, 0.45, 1))
            )
            i += 1
        for x in (-0.15, 0.15):
            y = y_row + sign * 0.13
            out.append(
                Box(f"distractor{i}", DISTRACTOR, (x, y, DISTRACTOR[2] / 2), rgba=(0.45, 0.45, 0.45, 1))
            )
            i += 1
    return tuple(out)


def build_scene(inst: KitchenInstance, seed: int | None = None) -> Scene:
    """x0: the six foods shuffled over the paper's six table positions."""
    rng = np.random.default_rng([inst.seed if seed is None else seed, inst.n, 0xF00D])
    order = rng.permutation(len(SLOTS))
    objects = tuple(
        Box(
            food,
            FOOD_SIZE,
            (SLOTS[k][0], SLOTS[k][1], FOOD_SIZE[2] / 2),
            rgba=FOOD_RGBA[food],
            mass=0.1,
            friction=1.0,
        )
        for food, k in zip(inst.foods, order)
    )
    return Scene(
        robot="iiwa",
        table=TABLE,
        objects=objects,
        fixtures=_distractors(),
        regions=(SINK, STOVE),
        cameras=CAMERAS,
        domain="kitchen",
    )


def with_extra_distractors(scene: Scene, count: int, seed: int) -> Scene:
    """``scene`` with ``count`` more grey distractors at random free spots of the table: clear of
    the robot's base, the food slots, the sink, the stove and the put-down area, and of each other
    (the paper's Kitchen, made harder)."""
    from kinotamp.errors import SceneError

    rng = np.random.default_rng([seed, count, 0xD15])
    (ax, ay), (ahx, ahy) = TABLE_AREA
    boxes = [*scene.objects, *scene.fixtures]
    extra: list[Box] = []
    half = DISTRACTOR[0] / 2
    for _ in range(2000):
        if len(extra) == count:
            break
        x, y = float(rng.uniform(-0.35, 0.75)), float(rng.uniform(-0.68, 0.68))
        if np.hypot(x, y) < 0.25:  # the iiwa's base
            continue
        if abs(x - ax) < ahx + half + 0.06 and abs(y - ay) < ahy + half + 0.06:
            continue
        if any(
            abs(x - r.center[0]) < r.size[0] / 2 + half + 0.05
            and abs(y - r.center[1]) < r.size[1] / 2 + half + 0.05
            for r in scene.regions
        ):
            continue
        if any(np.hypot(x - sx, y - sy) < 0.12 for sx, sy in SLOTS):
            continue
        if any(
            abs(x - b.pos[0]) < b.size[0] / 2 + half + 0.04
            and abs(y - b.pos[1]) < b.size[1] / 2 + half + 0.04
            for b in [*boxes, *extra]
        ):
            continue
        extra.append(
            Box(
                f"distractor{len(scene.fixtures) + len(extra)}",
                DISTRACTOR,
                (x, y, DISTRACTOR[2] / 2),
                rgba=(0.45, 0.45, 0.45, 1),
            )
        )
    if len(extra) < count:
        raise SceneError(
            f"room for only {len(extra)} more distractors on the kitchen table, asked for {count}"
        )
    import dataclasses

    return dataclasses.replace(scene, fixtures=(*scene.fixtures, *extra))
