"""Procedural multi-room indoor scenes: COLMAR's embedded default dataset.

A seed fixes everything: the floor plan, the doors, the clutter and the colours.
The plan is a rectangle cut into strips, each strip cut into rooms, so walls
between strips are staggered and the layout stays a guillotine partition. Doors
follow a random spanning tree of the room-adjacency graph (plus a few extra
doors for loops), so the free space is one connected region. The exterior is
closed: floor slab, ceiling slab and four walls, with no openings outside.

Conventions (DESIGN.md): z up, metres, the floor's top surface at z = 0.
Every part (room floor, ceiling, wall segment, lintel, furniture item) is its own
block of vertices with its own colour; parts never share vertices.
"""

from __future__ import annotations

import colorsys
import operator
from dataclasses import dataclass

import numpy as np
import trimesh

from colmar.errors import SceneError

TRAIN_SEED_START = 0
EVAL_SEED_START = 1_000_000

MIN_ROOMS, MAX_ROOMS = 1, 8
DEFAULT_MIN_ROOMS = 2
MAX_STRIPS = 3

ROOM_SIDE_MIN, ROOM_SIDE_MAX = 2.5, 5.0
MAX_FLOOR_AREA = 70.0
CEILING_HEIGHT_RANGE = (2.4, 3.0)
WALL_THICKNESS = 0.1
SLAB_THICKNESS = 0.1

DOOR_WIDTH_RANGE = (0.9, 1.1)
DOOR_HEIGHT = 2.1
DOOR_JAMB = 0.15  # wall kept between a door and the perpendicular wall's face
EXTRA_DOOR_PROBABILITY = 0.3

ITEMS_PER_ROOM = (1, 5)
ITEM_PLACEMENT_ATTEMPTS = 30
DOOR_CLEARANCE = 0.6  # free depth kept in front of each door
DOOR_SIDE_CLEARANCE = 0.2  # and beyond each jamb, along the wall
ITEM_GAP = 0.6  # between items, so no pocket of free space gets sealed off
WALL_GAP = 0.02  # items against a wall stand just off it
CEILING_CLEARANCE = 0.5
MAX_CLUTTER_FRACTION = 0.35  # of a room's floor
MAX_ALONG_WALL_FRACTION = 0.6
MAX_DEPTH_FRACTION = 0.3
CYLINDER_SECTIONS = 16
VERTEX_DECIMALS = 6

ITEM_KINDS = ("box", "table", "shelf", "cylinder")
FREE_STANDING_KINDS = ("table", "cylinder")


@dataclass(frozen=True)
class Rect:
    """Axis-aligned rectangle in the floor plane."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def depth(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.depth

    def grown(self, margin: float) -> Rect:
        return Rect(self.x0 - margin, self.y0 - margin, self.x1 + margin, self.y1 + margin)

    def overlaps(self, other: Rect) -> bool:
        return (
            self.x0 < other.x1 and other.x0 < self.x1 and self.y0 < other.y1 and other.y0 < self.y1
        )

    def as_list(self) -> list[float]:
        return [float(v) for v in (self.x0, self.y0, self.x1, self.y1)]


@dataclass(frozen=True)
class WallRun:
    """A straight wall line: along x at y = `line` (along_x) or along y at x = `line`."""

    along_x: bool
    line: float
    start: float
    end: float


@dataclass(frozen=True)
class Opening:
    """Where two rooms share a run, the stretch of it that can hold a door."""

    rooms: tuple[int, int]
    run: int
    start: float
    end: float


@dataclass(frozen=True)
class Door:
    rooms: tuple[int, int]
    run: int
    start: float
    end: float
    height: float

    def clearance_zone(self, runs: list[WallRun]) -> Rect:
        """Floor area on both sides of the door that clutter must leave free."""
        run = runs[self.run]
        across = WALL_THICKNESS / 2 + DOOR_CLEARANCE
        lo, hi = self.start - DOOR_SIDE_CLEARANCE, self.end + DOOR_SIDE_CLEARANCE
        if run.along_x:
            return Rect(lo, run.line - across, hi, run.line + across)
        return Rect(run.line - across, lo, run.line + across, hi)


@dataclass(frozen=True)
class FloorPlan:
    width: float
    depth: float
    rooms: list[Rect]  # cells; walls are centred on their edges
    runs: list[WallRun]
    openings: list[Opening]


@dataclass(frozen=True)
class Item:
    kind: str
    footprint: Rect
    height: float
    along_x: bool  # the item's long side runs along x
    boards: int  # shelves only


def generate_procedural_mesh(seed: int, n_rooms: int | None = None) -> trimesh.Trimesh:
    """Seeded multi-room indoor scene as one vertex-coloured mesh.

    The room count is drawn from the seed in 2..8 unless `n_rooms` (1..8) is given.
    The layout is in `mesh.metadata['colmar']`; it does not enter PLY exports.
    """
    seed = _validated_seed(seed)
    rng = np.random.default_rng(seed)
    # Drawn even when overridden, so the rest of the stream does not depend on it.
    drawn_rooms = int(rng.integers(DEFAULT_MIN_ROOMS, MAX_ROOMS + 1))
    rooms = drawn_rooms if n_rooms is None else _validated_room_count(n_rooms)

    plan = _sample_floor_plan(rooms, rng)
    ceiling_height = float(rng.uniform(*CEILING_HEIGHT_RANGE))
    doors = _sample_doors(plan, rng)
    door_zones = [door.clearance_zone(plan.runs) for door in doors]
    max_item_height = ceiling_height - CEILING_CLEARANCE
    items = [
        _place_items(_interior(room), door_zones, max_item_height, rng) for room in plan.rooms
    ]

    parts = (
        [_floor_part(room) for room in plan.rooms]
        + [_ceiling_part(plan, ceiling_height)]
        + _wall_parts(plan, doors, ceiling_height)
        + [_item_part(item) for room_items in items for item in room_items]
    )
    mesh = _colored_union(parts, rng)

    quarter_turn = bool(rng.integers(2))
    if quarter_turn:
        mesh.vertices = _quarter_turn(mesh.vertices, plan.depth)
    mesh.vertices = np.round(mesh.vertices, VERTEX_DECIMALS)
    mesh.metadata["colmar"] = _layout_metadata(
        seed, plan, doors, items, ceiling_height, quarter_turn
    )
    return mesh


def train_seeds(count: int) -> list[int]:
    """The first `count` seeds of the training split."""
    return _seed_range(TRAIN_SEED_START, count, limit=EVAL_SEED_START - TRAIN_SEED_START)


def eval_seeds(count: int) -> list[int]:
    """The first `count` seeds of the evaluation split, disjoint from training."""
    return _seed_range(EVAL_SEED_START, count, limit=None)


def _seed_range(start: int, count: int, limit: int | None) -> list[int]:
    count = operator.index(count)
    if count < 1:
        raise SceneError(f"seed count must be >= 1, got {count}")
    if limit is not None and count > limit:
        raise SceneError(f"seed count {count} would run into the next split (at most {limit})")
    return list(range(start, start + count))


def _validated_seed(seed: int) -> int:
    seed = operator.index(seed)
    if seed < 0:
        raise SceneError(f"procedural seed must be >= 0, got {seed}")
    return seed


def _validated_room_count(n_rooms: int) -> int:
    n_rooms = operator.index(n_rooms)
    if not MIN_ROOMS <= n_rooms <= MAX_ROOMS:
        raise SceneError(f"procedural room count must be {MIN_ROOMS}-{MAX_ROOMS}, got {n_rooms}")
    return n_rooms


# ---------------------------------------------------------------- floor plan


def _strip_room_counts(n_rooms: int, strips: int) -> list[int]:
    base, extra = divmod(n_rooms, strips)
    return [base + 1] * extra + [base] * (strips - extra)


def _strip_layout_fits(counts: list[int]) -> bool:
    """Whether one plan width serves every strip with rooms of legal width and area."""
    most, fewest = max(counts), min(counts)
    width_range_exists = ROOM_SIDE_MIN * most <= ROOM_SIDE_MAX * fewest
    area_fits = ROOM_SIDE_MIN**2 * most * len(counts) <= MAX_FLOOR_AREA
    compact = most <= len(counts) + 2  # no long corridors of rooms
    return width_range_exists and area_fits and compact


def _sample_floor_plan(n_rooms: int, rng: np.random.Generator) -> FloorPlan:
    layouts = [
        _strip_room_counts(n_rooms, strips)
        for strips in range(1, min(n_rooms, MAX_STRIPS) + 1)
        if _strip_layout_fits(_strip_room_counts(n_rooms, strips))
    ]
    counts = [int(c) for c in rng.permutation(layouts[int(rng.integers(len(layouts)))])]
    strips = len(counts)

    max_width = min(ROOM_SIDE_MAX * min(counts), MAX_FLOOR_AREA / (ROOM_SIDE_MIN * strips))
    width = float(rng.uniform(ROOM_SIDE_MIN * max(counts), max_width))
    max_strip_depth = min(ROOM_SIDE_MAX, MAX_FLOOR_AREA / (width * strips))
    depths = rng.uniform(ROOM_SIDE_MIN, max_strip_depth, size=strips)
    strip_edges = np.concatenate([[0.0], np.cumsum(depths)])

    cuts_per_strip = [_room_cuts(width, count, rng) for count in counts]
    rooms = [
        Rect(float(cuts[j]), float(strip_edges[i]), float(cuts[j + 1]), float(strip_edges[i + 1]))
        for i, cuts in enumerate(cuts_per_strip)
        for j in range(len(cuts) - 1)
    ]
    runs, openings = _walls_and_openings(width, strip_edges, cuts_per_strip)
    return FloorPlan(width, float(strip_edges[-1]), rooms, runs, openings)


def _room_cuts(width: float, count: int, rng: np.random.Generator) -> np.ndarray:
    """x positions of a strip's room boundaries, 0 .. width, every room of legal width."""
    cuts = [0.0]
    for left in range(count, 1, -1):
        remaining = width - cuts[-1]
        low = max(ROOM_SIDE_MIN, remaining - ROOM_SIDE_MAX * (left - 1))
        high = min(ROOM_SIDE_MAX, remaining - ROOM_SIDE_MIN * (left - 1))
        cuts.append(cuts[-1] + float(rng.uniform(low, high)))
    cuts.append(width)
    return np.array(cuts)


def _walls_and_openings(
    width: float, strip_edges: np.ndarray, cuts_per_strip: list[np.ndarray]
) -> tuple[list[WallRun], list[Opening]]:
    """Wall lines of the plan and the stretches where neighbouring rooms could get a door.

    Runs abut without overlapping: lines between strips span the whole plan, and
    lines across a strip stop at the faces of the lines above and below it.
    """
    half = WALL_THICKNESS / 2
    depth = float(strip_edges[-1])
    first_room = np.concatenate([[0], np.cumsum([len(c) - 1 for c in cuts_per_strip])])
    runs: list[WallRun] = []
    openings: list[Opening] = []

    for k, y in enumerate(strip_edges):
        exterior = k in (0, len(strip_edges) - 1)
        start, end = (-half, width + half) if exterior else (half, width - half)
        runs.append(WallRun(True, float(y), start, end))
        if not exterior:
            openings += _openings_between_strips(
                len(runs) - 1, cuts_per_strip[k - 1], cuts_per_strip[k],
                int(first_room[k - 1]), int(first_room[k]),
            )

    runs += [WallRun(False, 0.0, half, depth - half), WallRun(False, width, half, depth - half)]
    for i, cuts in enumerate(cuts_per_strip):
        for j in range(1, len(cuts) - 1):
            start, end = float(strip_edges[i]) + half, float(strip_edges[i + 1]) - half
            runs.append(WallRun(False, float(cuts[j]), start, end))
            room = int(first_room[i]) + j
            openings.append(Opening((room - 1, room), len(runs) - 1, start, end))
    return runs, openings


def _openings_between_strips(
    run: int, lower_cuts: np.ndarray, upper_cuts: np.ndarray, lower_first: int, upper_first: int
) -> list[Opening]:
    half = WALL_THICKNESS / 2
    openings = []
    for a in range(len(lower_cuts) - 1):
        for b in range(len(upper_cuts) - 1):
            start = max(lower_cuts[a], upper_cuts[b]) + half
            end = min(lower_cuts[a + 1], upper_cuts[b + 1]) - half
            if end - start >= DOOR_WIDTH_RANGE[0] + 2 * DOOR_JAMB:
                openings.append(Opening((lower_first + a, upper_first + b), run, start, end))
    return openings


# --------------------------------------------------------------------- doors


def _sample_doors(plan: FloorPlan, rng: np.random.Generator) -> list[Door]:
    """A door for every edge of a random spanning tree, and now and then one more."""
    order = rng.permutation(len(plan.openings))
    component = list(range(len(plan.rooms)))
    doors = []
    for index in order:
        opening = plan.openings[int(index)]
        a, b = (_root(component, room) for room in opening.rooms)
        joins_components = a != b
        if joins_components:
            component[a] = b
        if joins_components or rng.random() < EXTRA_DOOR_PROBABILITY:
            doors.append(_door_in(opening, rng))
    return doors


def _root(component: list[int], room: int) -> int:
    while component[room] != room:
        room = component[room]
    return room


def _door_in(opening: Opening, rng: np.random.Generator) -> Door:
    room_for_door = opening.end - opening.start - 2 * DOOR_JAMB
    width = float(rng.uniform(DOOR_WIDTH_RANGE[0], min(DOOR_WIDTH_RANGE[1], room_for_door)))
    start = opening.start + DOOR_JAMB + float(rng.uniform(0.0, room_for_door - width))
    return Door(opening.rooms, opening.run, start, start + width, DOOR_HEIGHT)


# ------------------------------------------------------------------- clutter


def _interior(room: Rect) -> Rect:
    return room.grown(-WALL_THICKNESS / 2)


def _place_items(
    interior: Rect, keep_out: list[Rect], max_height: float, rng: np.random.Generator
) -> list[Item]:
    """1-5 items that keep clear of doors and of each other; a try that fails is dropped."""
    wanted = int(rng.integers(ITEMS_PER_ROOM[0], ITEMS_PER_ROOM[1] + 1))
    items: list[Item] = []
    for _ in range(wanted):
        for _ in range(ITEM_PLACEMENT_ATTEMPTS):
            item = _sample_item(interior, max_height, rng)
            if item is not None and _fits(item, items, interior, keep_out):
                items.append(item)
                break
    return items


def _fits(item: Item, placed: list[Item], interior: Rect, keep_out: list[Rect]) -> bool:
    cluttered = item.footprint.area + sum(other.footprint.area for other in placed)
    return (
        cluttered <= MAX_CLUTTER_FRACTION * interior.area
        and not any(item.footprint.overlaps(zone) for zone in keep_out)
        and not any(item.footprint.overlaps(o.footprint.grown(ITEM_GAP)) for o in placed)
    )


def _sample_item(interior: Rect, max_height: float, rng: np.random.Generator) -> Item | None:
    """An item against a wall, or free-standing in the open for tables and cylinders."""
    kind = ITEM_KINDS[int(rng.integers(len(ITEM_KINDS)))]
    length, depth, height = _item_size(kind, rng)
    boards = int(rng.integers(3, 6)) if kind == "shelf" else 0
    if kind in FREE_STANDING_KINDS and rng.random() < 0.5:
        along_x = bool(rng.integers(2))
        footprint = _free_standing_footprint(interior, length, depth, along_x, rng)
    else:
        side = int(rng.integers(4))
        along_x = side < 2
        footprint = _against_wall_footprint(interior, length, depth, side, rng)
    if footprint is None:
        return None
    return Item(kind, footprint, min(height, max_height), along_x, boards)


def _item_size(kind: str, rng: np.random.Generator) -> tuple[float, float, float]:
    """(length along its wall, depth, height) in metres."""
    if kind == "box":  # cabinets, beds, sofas
        return rng.uniform(0.5, 2.0), rng.uniform(0.4, 1.0), rng.uniform(0.4, 1.9)
    if kind == "table":
        return rng.uniform(0.8, 1.6), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.8)
    if kind == "shelf":
        return rng.uniform(0.6, 1.2), rng.uniform(0.28, 0.4), rng.uniform(1.2, 2.0)
    diameter = 2 * rng.uniform(0.15, 0.4)  # cylinder: barrels, pots, pillars
    return diameter, diameter, rng.uniform(0.4, 1.2)


def _against_wall_footprint(
    interior: Rect, length: float, depth: float, side: int, rng: np.random.Generator
) -> Rect:
    """side 0/1: the wall at y0/y1 (item along x); 2/3: the wall at x0/x1 (along y)."""
    along_x = side < 2
    wall_length = interior.width if along_x else interior.depth
    room_depth = interior.depth if along_x else interior.width
    length = min(length, MAX_ALONG_WALL_FRACTION * wall_length)
    depth = min(depth, MAX_DEPTH_FRACTION * room_depth)
    offset = float(rng.uniform(WALL_GAP, wall_length - length - WALL_GAP))
    if along_x:
        x0 = interior.x0 + offset
        y0 = interior.y0 + WALL_GAP if side == 0 else interior.y1 - WALL_GAP - depth
        return Rect(x0, y0, x0 + length, y0 + depth)
    y0 = interior.y0 + offset
    x0 = interior.x0 + WALL_GAP if side == 2 else interior.x1 - WALL_GAP - depth
    return Rect(x0, y0, x0 + depth, y0 + length)


def _free_standing_footprint(
    interior: Rect, length: float, depth: float, along_x: bool, rng: np.random.Generator
) -> Rect | None:
    size_x, size_y = (length, depth) if along_x else (depth, length)
    room = interior.grown(-ITEM_GAP)
    if room.width < size_x or room.depth < size_y:
        return None
    x0 = float(rng.uniform(room.x0, room.x1 - size_x))
    y0 = float(rng.uniform(room.y0, room.y1 - size_y))
    return Rect(x0, y0, x0 + size_x, y0 + size_y)


# ------------------------------------------------------------------ geometry


def _box(x0: float, y0: float, z0: float, x1: float, y1: float, z1: float) -> trimesh.Trimesh:
    return trimesh.creation.box(bounds=[[x0, y0, z0], [x1, y1, z1]])


def _floor_part(room: Rect) -> trimesh.Trimesh:
    return _box(room.x0, room.y0, -SLAB_THICKNESS, room.x1, room.y1, 0.0)


def _ceiling_part(plan: FloorPlan, height: float) -> trimesh.Trimesh:
    half = WALL_THICKNESS / 2
    return _box(-half, -half, height, plan.width + half, plan.depth + half, height + SLAB_THICKNESS)


def _wall_parts(plan: FloorPlan, doors: list[Door], height: float) -> list[trimesh.Trimesh]:
    """Each run as full-height segments around its door gaps, with a lintel over each gap."""
    parts = []
    for index, run in enumerate(plan.runs):
        gaps = sorted((door.start, door.end, door.height) for door in doors if door.run == index)
        solid_from = run.start
        for start, end, door_height in gaps:
            parts.append(_wall_box(run, solid_from, start, 0.0, height))
            parts.append(_wall_box(run, start, end, door_height, height))
            solid_from = end
        parts.append(_wall_box(run, solid_from, run.end, 0.0, height))
    return parts


def _wall_box(run: WallRun, start: float, end: float, z0: float, z1: float) -> trimesh.Trimesh:
    half = WALL_THICKNESS / 2
    if run.along_x:
        return _box(start, run.line - half, z0, end, run.line + half, z1)
    return _box(run.line - half, start, z0, run.line + half, end, z1)


def _item_part(item: Item) -> trimesh.Trimesh:
    builders = {"box": _box_item, "table": _table, "shelf": _shelf, "cylinder": _cylinder}
    return trimesh.util.concatenate(builders[item.kind](item))


def _box_item(item: Item) -> list[trimesh.Trimesh]:
    f = item.footprint
    return [_box(f.x0, f.y0, 0.0, f.x1, f.y1, item.height)]


def _table(item: Item) -> list[trimesh.Trimesh]:
    f, top, leg, inset = item.footprint, 0.04, 0.045, 0.03
    under_top = item.height - top
    legs = [
        _box(x, y, 0.0, x + leg, y + leg, under_top)
        for x in (f.x0 + inset, f.x1 - inset - leg)
        for y in (f.y0 + inset, f.y1 - inset - leg)
    ]
    return [_box(f.x0, f.y0, under_top, f.x1, f.y1, item.height)] + legs


def _shelf(item: Item) -> list[trimesh.Trimesh]:
    """Two side panels at the ends of its long side, boards spaced evenly between them."""
    f, panel = item.footprint, 0.025
    heights = np.linspace(0.0, item.height - panel, item.boards)
    if item.along_x:
        sides = [_box(f.x0, f.y0, 0.0, f.x0 + panel, f.y1, item.height),
                 _box(f.x1 - panel, f.y0, 0.0, f.x1, f.y1, item.height)]
        boards = [_box(f.x0 + panel, f.y0, z, f.x1 - panel, f.y1, z + panel) for z in heights]
    else:
        sides = [_box(f.x0, f.y0, 0.0, f.x1, f.y0 + panel, item.height),
                 _box(f.x0, f.y1 - panel, 0.0, f.x1, f.y1, item.height)]
        boards = [_box(f.x0, f.y0 + panel, z, f.x1, f.y1 - panel, z + panel) for z in heights]
    return sides + boards


def _cylinder(item: Item) -> list[trimesh.Trimesh]:
    f = item.footprint
    center = ((f.x0 + f.x1) / 2, (f.y0 + f.y1) / 2)
    radius = min(f.width, f.depth) / 2
    segment = [[*center, 0.0], [*center, item.height]]
    return [trimesh.creation.cylinder(radius, segment=segment, sections=CYLINDER_SECTIONS)]


def _colored_union(parts: list[trimesh.Trimesh], rng: np.random.Generator) -> trimesh.Trimesh:
    """Concatenate parts, each painted one seeded colour, without merging any vertices."""
    for part in parts:
        part.visual.vertex_colors = _random_color(rng)
    return trimesh.util.concatenate(parts)


def _random_color(rng: np.random.Generator) -> np.ndarray:
    # Muted, mid-bright colours keep every surface visible to an RGB camera.
    hue, saturation, value = rng.uniform(0, 1), rng.uniform(0.25, 0.75), rng.uniform(0.45, 0.95)
    rgb = np.round(np.array(colorsys.hsv_to_rgb(hue, saturation, value)) * 255)
    return np.array([*rgb, 255], dtype=np.uint8)


def _quarter_turn(points: np.ndarray, depth: float) -> np.ndarray:
    """Rotate the plan 90 degrees about z, (x, y) -> (depth - y, x): a proper rotation,
    so triangle winding (outward normals) is kept; the plan stays in x, y >= -wall/2."""
    turned = points.copy()
    turned[..., 0] = depth - points[..., 1]
    turned[..., 1] = points[..., 0]
    return turned


def _turned_rect(rect: Rect, depth: float, quarter_turn: bool) -> list[float]:
    if not quarter_turn:
        return rect.as_list()
    return [depth - rect.y1, rect.x0, depth - rect.y0, rect.x1]


def _layout_metadata(
    seed: int,
    plan: FloorPlan,
    doors: list[Door],
    items: list[list[Item]],
    ceiling_height: float,
    quarter_turn: bool,
) -> dict:
    """Plain lists and numbers, in the mesh's frame: room interiors and door centres."""
    door_entries = []
    for door in doors:
        run, middle = plan.runs[door.run], (door.start + door.end) / 2
        centre = np.array([middle, run.line] if run.along_x else [run.line, middle])
        if quarter_turn:
            centre = _quarter_turn(centre, plan.depth)
        door_entries.append(
            {
                "rooms": list(door.rooms),
                "center": [float(v) for v in centre],
                "width": float(door.end - door.start),
                "height": float(door.height),
            }
        )
    footprint = Rect(0.0, 0.0, plan.width, plan.depth)
    return {
        "seed": seed,
        "rooms": len(plan.rooms),
        "ceiling_height": ceiling_height,
        "footprint": _turned_rect(footprint, plan.depth, quarter_turn),
        "room_boxes": [_turned_rect(_interior(r), plan.depth, quarter_turn) for r in plan.rooms],
        "doors": door_entries,
        "items_per_room": [len(room_items) for room_items in items],
    }
