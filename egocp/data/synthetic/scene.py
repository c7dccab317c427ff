"""The synthetic kitchen: an axis-aligned room with counters, cabinets and appliances.

Units are millimetres (world frame: x east, y north, z up, floor at z = 0). Every object is
an axis-aligned box with a material per face group; materials name procedural textures
(see :mod:`egocp.data.synthetic.textures`). Stations are where a person stands and what
they look at while working there. The scene is plain data so that it can be written to the
dataset's metadata and the renderer rebuilt from it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np

__all__ = ["Box", "Station", "Kitchen", "default_kitchen"]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``lo <= p <= hi`` (mm) with a side and a top material."""

    name: str
    lo: tuple
    hi: tuple
    side: str
    top: str


@dataclass(frozen=True)
class Station:
    """A work place: where the head is (x, y in mm) and the point looked at (x, y, z)."""

    name: str
    stand: tuple
    target: tuple


@dataclass(frozen=True)
class Kitchen:
    """Room bounds, furniture boxes, room-face materials and stations (all in mm).

    ``room_faces`` maps ``floor, ceiling, west, east, south, north`` to material names.
    """

    room_lo: tuple
    room_hi: tuple
    room_faces: dict
    boxes: tuple
    stations: tuple
    texture_seed: int = 0
    units: str = "millimetre"
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        d = asdict(self)
        d["boxes"] = [asdict(b) for b in self.boxes]
        d["stations"] = [asdict(s) for s in self.stations]
        return d

    @classmethod
    def from_json(cls, d: dict) -> "Kitchen":
        return cls(
            room_lo=tuple(d["room_lo"]), room_hi=tuple(d["room_hi"]), room_faces=dict(d["room_faces"]),
            boxes=tuple(Box(b["name"], tuple(b["lo"]), tuple(b["hi"]), b["side"], b["top"]) for b in d["boxes"]),
            stations=tuple(Station(s["name"], tuple(s["stand"]), tuple(s["target"])) for s in d["stations"]),
            texture_seed=int(d.get("texture_seed", 0)), units=d.get("units", "millimetre"),
            extra=dict(d.get("extra", {})),
        )

    def materials(self) -> list[str]:
        """Every material name used, in a fixed order."""
        names = list(self.room_faces.values()) + [m for b in self.boxes for m in (b.side, b.top)]
        return sorted(set(names))

    def free(self, xy: np.ndarray, margin: float = 150.0) -> np.ndarray:
        """Whether standing points (N, 2) are inside the room and outside every box."""
        xy = np.atleast_2d(xy)
        ok = ((xy[:, 0] > self.room_lo[0] + margin) & (xy[:, 0] < self.room_hi[0] - margin)
              & (xy[:, 1] > self.room_lo[1] + margin) & (xy[:, 1] < self.room_hi[1] - margin))
        lo, hi = self._footprints                       # every box at once: (N, B) comparisons
        x, y = xy[:, :1], xy[:, 1:2]
        inside = (x > lo[:, 0] - margin) & (x < hi[:, 0] + margin) & (y > lo[:, 1] - margin) & (y < hi[:, 1] + margin)
        return ok & ~inside.any(axis=1)

    @cached_property
    def _footprints(self) -> tuple[np.ndarray, np.ndarray]:
        """The boxes' floor rectangles: lower and upper (x, y) corners, each (B, 2) in mm."""
        lo = np.array([b.lo[:2] for b in self.boxes], float).reshape(-1, 2)
        hi = np.array([b.hi[:2] for b in self.boxes], float).reshape(-1, 2)
        return lo, hi


def default_kitchen(texture_seed: int = 0) -> Kitchen:
    """A 4.0 m x 3.2 m x 2.6 m kitchen.

    North wall: tiled, with a counter run, a stove, a sink and upper cabinets; on the counters
    the clutter of a kitchen in use (a cutting board, a bread bin, bottles, a pot on the hob, a
    dish rack). West wall: shelves with labelled jars and a spice rack (rich texture). South
    wall: a poster, a wall calendar, a window and a radiator. East wall: plain paint, with a station facing it so
    that a still camera can stare at a blank surface. In the north-east an open fridge:
    shelves of food, and its door, plain but for a note, open against the east wall (with the
    east wall, the genuinely texture-poor views). A wooden table with a
    fruit bowl and a newspaper stands in the middle.
    """
    boxes = (
        Box("north_counter", (0, 2600, 0), (3200, 3200, 900), "wood_cabinet", "granite"),
        Box("stove", (1200, 2650, 900), (1800, 3200, 940), "metal", "stove_top"),
        Box("sink", (2350, 2700, 880), (2950, 3150, 905), "metal", "metal"),
        Box("upper_cabinets", (0, 2850, 1450), (3200, 3200, 2200), "wood_cabinet", "wood_cabinet"),
        Box("hood", (1200, 2750, 1600), (1800, 3200, 1900), "metal", "metal"),
        Box("fridge", (3300, 2500, 0), (4000, 3200, 1950), "metal_white", "metal_white"),
        Box("west_counter", (0, 300, 0), (600, 2300, 900), "wood_cabinet", "granite"),
        Box("west_shelf", (0, 500, 1300), (300, 2100, 1340), "wood", "jars"),
        Box("jars", (0, 550, 1340), (250, 2050, 1560), "jars", "jars"),
        Box("table", (1600, 1100, 700), (2600, 1800, 750), "wood", "wood"),
        Box("table_leg_a", (1650, 1150, 0), (1720, 1220, 700), "wood", "wood"),
        Box("table_leg_b", (2480, 1680, 0), (2550, 1750, 700), "wood", "wood"),
        # clutter of a kitchen in use
        Box("cutting_board", (480, 2720, 900), (920, 3000, 925), "wood", "cutting_board"),
        Box("bread_bin", (150, 2880, 900), (420, 3150, 1120), "labels_box", "labels_box"),
        Box("bottles", (960, 2980, 900), (1140, 3160, 1180), "bottles", "bottles"),
        Box("pot", (1330, 2780, 940), (1590, 3040, 1090), "pot", "metal"),
        Box("dish_rack", (2980, 2760, 900), (3190, 3120, 1060), "dish_rack", "dish_rack"),
        Box("spice_rack", (40, 950, 900), (230, 1650, 1010), "jars", "jars"),
        Box("fruit_bowl", (1980, 1300, 750), (2220, 1520, 850), "fruit", "fruit"),
        Box("newspaper", (2280, 1180, 750), (2520, 1460, 756), "newspaper", "newspaper"),
        Box("poster", (1400, 0, 1050), (2300, 15, 1750), "poster", "poster"),
        Box("window", (2700, 0, 1000), (3600, 20, 2000), "window", "window"),
        Box("radiator", (100, 0, 150), (1100, 60, 750), "dish_rack", "dish_rack"),
        Box("dishes", (2420, 2760, 880), (2880, 3090, 960), "fruit", "fruit"),
        Box("calendar", (600, 0, 1200), (900, 12, 1600), "newspaper", "newspaper"),
        # the fridge stands open while someone works at it: shelves of food behind the door
        # opening, the door itself (plain) swung open against the east wall
        Box("fridge_shelves", (3340, 2488, 80), (3960, 2500, 1880), "fridge_shelves", "metal_white"),
        Box("fridge_door", (3955, 1830, 20), (3985, 2480, 1930), "metal_white", "metal_white"),
        Box("fridge_note", (3947, 2150, 1280), (3955, 2300, 1440), "newspaper", "newspaper"),
    )
    stations = (
        Station("counter_left", (700, 2150), (700, 2900, 900)),
        Station("stove", (1500, 2150), (1500, 2950, 940)),
        Station("sink", (2650, 2150), (2650, 2900, 890)),
        Station("fridge", (3000, 1950), (3650, 2550, 1200)),
        Station("west_counter", (1050, 1300), (300, 1300, 900)),
        Station("table", (2100, 650), (2100, 1450, 750)),
        Station("blank_wall", (3350, 700), (4000, 700, 1450)),
    )
    faces = {"floor": "floor_tiles", "ceiling": "ceiling", "west": "jars_wall", "east": "paint",
             "south": "paint", "north": "wall_tiles"}
    return Kitchen((0, 0, 0), (4000, 3200, 2600), faces, boxes, stations, texture_seed)
