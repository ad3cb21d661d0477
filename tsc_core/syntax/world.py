"""World model and bulletin board: entity types and static regions.

A chart talks about *entities* (instances of a world-model type, e.g. ``vehicle``) and
*regions* (static road geometry such as lanes and areas). Both are declared on the chart's
bulletin board.

Entity types
------------
``vehicle``: ``x``, ``y`` [m] (centre of the rear axle), ``heading`` [rad, 0 = +x, counter-
clockwise], ``v`` [m/s], ``length`` [m] (default 4.5), ``width`` [m] (default 1.8),
``wheelbase`` [m] (default 2.8). The footprint is the ``length`` x ``width`` rectangle whose
centre lies ``wheelbase / 2`` ahead of the rear axle along the heading. Attributes with a
default need no column in a recorded trace.

Regions
-------
A region is one of (all lengths in metres):

- a lane, ``{y_min, y_max}``: the strip ``y_min < y < y_max`` over all x;
- a box, ``{x_min, x_max, y_min, y_max}``;
- a convex polygon, ``{polygon: [[x, y], ...]}``.

Every region exposes the attributes ``x_min``, ``x_max``, ``y_min``, ``y_max`` (its bounds;
``x_min = -inf`` and ``x_max = inf`` for a lane) for use in views, and a shapely geometry.
Regions must be convex: geometric predicates are exact for convex regions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import shapely
from shapely.geometry import Polygon, box

#: Lanes are unbounded in x; their shapely geometry is clipped to this half-length [m].
LANE_HALF_LENGTH = 1.0e6


@dataclass(frozen=True)
class EntityType:
    """A world-model class: its attributes, with a default value or ``None`` if required."""

    name: str
    attributes: Mapping[str, float | None]
    units: Mapping[str, str] = field(default_factory=dict)

    def required(self) -> tuple[str, ...]:
        return tuple(a for a, d in self.attributes.items() if d is None)


VEHICLE = EntityType(
    "vehicle",
    MappingProxyType(
        {
            "x": None,
            "y": None,
            "heading": None,
            "v": None,
            "length": 4.5,
            "width": 1.8,
            "wheelbase": 2.8,
        }
    ),
    MappingProxyType(
        {"x": "m", "y": "m", "heading": "rad", "v": "m/s", "length": "m", "width": "m", "wheelbase": "m"}
    ),
)

#: The entity types known to the world model, by name.
ENTITY_TYPES: Mapping[str, EntityType] = MappingProxyType({"vehicle": VEHICLE})

#: Attributes of a vehicle that the footprint needs.
FOOTPRINT_ATTRIBUTES = ("x", "y", "heading", "length", "width", "wheelbase")

REGION_ATTRIBUTES = ("x_min", "x_max", "y_min", "y_max")


class RegionError(ValueError):
    """A region specification is malformed; the message says what is wrong."""


@dataclass(frozen=True)
class Region:
    """A named static region. ``spec`` is exactly what the chart file says (for round trips)."""

    name: str
    kind: str  # "lane" | "box" | "polygon"
    spec: Mapping[str, object]
    geometry: Polygon
    vertices: np.ndarray  # (m, 2) counter-clockwise convex polygon, for vectorized predicates

    def attribute(self, attr: str) -> float:
        if self.kind == "lane" and attr in ("x_min", "x_max"):
            return -math.inf if attr == "x_min" else math.inf
        x0, y0, x1, y1 = self.geometry.bounds
        return {"x_min": x0, "x_max": x1, "y_min": y0, "y_max": y1}[attr]

    @staticmethod
    def from_spec(name: str, spec: Mapping[str, object]) -> Region:
        """Build a region from its chart-file mapping; raises :class:`RegionError`."""
        if not isinstance(spec, Mapping):
            raise RegionError("a region must be a mapping such as {y_min: -4.0, y_max: 0.0}")
        keys = set(spec)

        def num(key: str) -> float:
            value = spec[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise RegionError(f"{key} must be a finite number, got {value!r}")
            return float(value)

        if keys == {"y_min", "y_max"}:
            y0, y1 = num("y_min"), num("y_max")
            if not y0 < y1:
                raise RegionError(f"y_min ({y0}) must be less than y_max ({y1})")
            geom = box(-LANE_HALF_LENGTH, y0, LANE_HALF_LENGTH, y1)
            kind = "lane"
        elif keys == {"x_min", "x_max", "y_min", "y_max"}:
            x0, x1, y0, y1 = num("x_min"), num("x_max"), num("y_min"), num("y_max")
            if not (x0 < x1 and y0 < y1):
                raise RegionError("a box needs x_min < x_max and y_min < y_max")
            geom = box(x0, y0, x1, y1)
            kind = "box"
        elif keys == {"polygon"}:
            pts = spec["polygon"]
            try:
                arr = np.asarray(pts, dtype=float)
            except (TypeError, ValueError) as exc:
                raise RegionError(f"polygon must be a list of [x, y] pairs: {exc}") from None
            if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3 or not np.isfinite(arr).all():
                raise RegionError("polygon must be a list of at least three finite [x, y] pairs")
            geom = Polygon(arr)
            if not geom.is_valid or geom.area <= 0:
                raise RegionError("polygon is not a valid simple polygon with positive area")
            if not math.isclose(geom.convex_hull.area, geom.area, rel_tol=1e-9):
                raise RegionError("polygon must be convex (geometric predicates are exact for convex regions)")
            kind = "polygon"
        else:
            known = "{y_min, y_max} (lane), {x_min, x_max, y_min, y_max} (box) or {polygon: [[x, y], ...]}"
            raise RegionError(f"unknown region keys {sorted(map(str, keys))}; expected {known}")
        geom = shapely.normalize(geom)
        ring = np.asarray(shapely.geometry.polygon.orient(geom, 1.0).exterior.coords)[:-1]
        return Region(name, kind, MappingProxyType(dict(spec)), geom, ring)


@dataclass(frozen=True)
class BulletinBoard:
    """The entities (name -> type) and regions (name -> Region) a chart talks about."""

    entities: Mapping[str, EntityType]
    regions: Mapping[str, Region]

    @staticmethod
    def from_specs(entities: Mapping[str, str], regions: Mapping[str, Mapping[str, object]]) -> BulletinBoard:
        ents = {}
        for name, tname in entities.items():
            if tname not in ENTITY_TYPES:
                raise KeyError(tname)
            ents[name] = ENTITY_TYPES[tname]
        regs = {name: Region.from_spec(name, spec) for name, spec in regions.items()}
        return BulletinBoard(MappingProxyType(ents), MappingProxyType(regs))
