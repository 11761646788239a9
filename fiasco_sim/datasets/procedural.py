"""Procedural grocery classes: the embedded default dataset and the MuJoCo items' texture source.

Classes form a coarse/fine hierarchy. A *coarse kind* (apple, milk carton, soda can, ...) fixes
the shape, palette and layout of its fine classes; fine classes (varieties, brands) of one kind
differ only in subtle attributes -- a hue shift of 6-16 degrees, the blush amount, the number of
streaks or stripes, the position of the label band, the logo glyph, the sticker colour -- and
each pair of fine classes of a kind differs in at least two of them. Each *instance* then varies
(hue/saturation/brightness jitter, skin mottling, speckles, print offset) and each *photo* adds
viewpoint (rotation, wrap angle, scale, position, partial crop), lighting, shadow, background,
blur and sensor noise.

The appearance of a class depends only on ``(seed, coarse kind, variety)``, and the fine id of a
(kind, variety) slot depends only on the family filter, never on ``n_classes``: the first ``n``
classes of a bigger generator are the same classes, pixel for pixel.
"""

from __future__ import annotations

import colorsys
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from fiasco_sim.datasets.base import LabelledImages
from fiasco_sim.errors import FiascoError
from fiasco_sim.seeding import derive_rng

SHAPES = ("box", "can", "bottle", "sphere", "ellipsoid", "capsule", "bag")
FAMILIES = ("fruit", "vegetable", "package", "can", "bottle", "bag")
PRODUCE_FAMILIES = ("fruit", "vegetable")
VARIETIES_PER_KIND = 12
SPLIT_OFFSETS = {"train": 0, "val": 100_000, "test": 200_000}
INSTANCES_PER_SPLIT = 100_000
_VERSION = "v1"


@dataclass(frozen=True)
class ClassInfo:
    """One fine class: its ids, names, the MuJoCo item template (``shape``), family and size."""

    fine_id: int
    name: str
    coarse_id: int
    coarse_name: str
    shape: str
    family: str = ""
    extent: tuple[float, float, float] = (0.08, 0.08, 0.08)  # full size x, y, z in metres


@dataclass(frozen=True)
class _Kind:
    name: str
    family: str
    shape: str
    hsv: tuple[float, float, float]  # hue in degrees, saturation, value
    second_hsv: tuple[float, float, float]  # blush (produce) or band colour (packages)
    extent: tuple[float, float, float]
    varieties: tuple[str, ...]
    speckle: float = 0.0  # speckle density (produce)
    streaky: bool = False  # streaks/stripes along the fruit (melon, cucumber, onion)
    sticker: bool = False  # a PLU sticker whose colour is a fine cue
    gloss: float = 0.3
    stem: bool = False


_KINDS: tuple[_Kind, ...] = (
    # fruit
    _Kind(
        "Apple",
        "fruit",
        "sphere",
        (8, 0.78, 0.78),
        (48, 0.75, 0.85),
        (0.08, 0.08, 0.075),
        ("Braeburn", "Gala", "Fuji", "Jonagold", "Elstar", "Cox", "Jazz", "Envy"),
        speckle=0.5,
        sticker=True,
        gloss=0.6,
        stem=True,
    ),
    _Kind(
        "Orange",
        "fruit",
        "sphere",
        (28, 0.88, 0.92),
        (18, 0.9, 0.8),
        (0.08, 0.08, 0.08),
        ("Navel", "Valencia", "Blood", "Cara-Cara", "Seville"),
        speckle=1.5,
        sticker=True,
        gloss=0.35,
    ),
    _Kind(
        "Lemon",
        "fruit",
        "ellipsoid",
        (52, 0.82, 0.93),
        (70, 0.7, 0.8),
        (0.09, 0.065, 0.065),
        ("Eureka", "Lisbon", "Meyer", "Femminello"),
        speckle=1.2,
        sticker=True,
        gloss=0.35,
    ),
    _Kind(
        "Pear",
        "fruit",
        "ellipsoid",
        (66, 0.62, 0.74),
        (30, 0.6, 0.65),
        (0.07, 0.07, 0.1),
        ("Conference", "Anjou", "Bosc", "Williams", "Comice"),
        speckle=1.0,
        gloss=0.2,
        stem=True,
    ),
    _Kind(
        "Banana",
        "fruit",
        "capsule",
        (50, 0.82, 0.9),
        (35, 0.85, 0.35),
        (0.19, 0.04, 0.04),
        ("Cavendish", "Lady-Finger", "Plantain", "Red-Banana"),
        speckle=0.8,
        sticker=True,
        gloss=0.15,
    ),
    _Kind(
        "Kiwi",
        "fruit",
        "ellipsoid",
        (34, 0.55, 0.45),
        (28, 0.5, 0.3),
        (0.07, 0.055, 0.055),
        ("Hayward", "Gold", "Baby-Kiwi"),
        speckle=2.0,
        gloss=0.05,
    ),
    _Kind(
        "Melon",
        "fruit",
        "sphere",
        (78, 0.42, 0.72),
        (100, 0.55, 0.45),
        (0.16, 0.16, 0.15),
        ("Cantaloupe", "Galia", "Charentais", "Ogen", "Piel-de-Sapo"),
        speckle=0.6,
        streaky=True,
        gloss=0.2,
    ),
    _Kind(
        "Mango",
        "fruit",
        "ellipsoid",
        (42, 0.8, 0.85),
        (5, 0.75, 0.7),
        (0.11, 0.08, 0.08),
        ("Kent", "Keitt", "Ataulfo", "Tommy"),
        speckle=0.7,
        sticker=True,
        gloss=0.4,
    ),
    _Kind(
        "Peach",
        "fruit",
        "sphere",
        (26, 0.6, 0.92),
        (355, 0.7, 0.7),
        (0.075, 0.075, 0.075),
        ("Peach", "Nectarine", "Apricot", "Flat-Peach"),
        speckle=0.4,
        gloss=0.15,
    ),
    # vegetables
    _Kind(
        "Tomato",
        "vegetable",
        "sphere",
        (4, 0.85, 0.82),
        (30, 0.8, 0.85),
        (0.07, 0.07, 0.06),
        ("Regular", "Vine", "Beef", "Cherry", "Plum-Tomato"),
        speckle=0.2,
        gloss=0.75,
        stem=True,
    ),
    _Kind(
        "Pepper",
        "vegetable",
        "ellipsoid",
        (2, 0.9, 0.75),
        (45, 0.9, 0.9),
        (0.08, 0.08, 0.1),
        ("Bell", "Sweet", "Romano", "Palermo"),
        gloss=0.8,
        stem=True,
    ),
    _Kind(
        "Cucumber",
        "vegetable",
        "capsule",
        (112, 0.6, 0.42),
        (90, 0.5, 0.65),
        (0.25, 0.05, 0.05),
        ("English", "Mini", "Pickling"),
        speckle=0.9,
        streaky=True,
        gloss=0.5,
    ),
    _Kind(
        "Carrot",
        "vegetable",
        "capsule",
        (24, 0.88, 0.88),
        (30, 0.6, 0.6),
        (0.17, 0.035, 0.035),
        ("Nantes", "Chantenay", "Imperator", "Baby-Carrot"),
        speckle=0.3,
        streaky=True,
        gloss=0.2,
    ),
    _Kind(
        "Potato",
        "vegetable",
        "ellipsoid",
        (36, 0.45, 0.7),
        (20, 0.5, 0.45),
        (0.09, 0.065, 0.06),
        ("Floury", "Solid", "Sweet-Potato", "Red-Potato"),
        speckle=2.2,
        gloss=0.05,
    ),
    _Kind(
        "Onion",
        "vegetable",
        "sphere",
        (30, 0.62, 0.66),
        (20, 0.55, 0.4),
        (0.075, 0.075, 0.07),
        ("Brown", "Spanish", "Sweet-Onion", "Shallot"),
        streaky=True,
        gloss=0.3,
        stem=True,
    ),
    _Kind(
        "Eggplant",
        "vegetable",
        "ellipsoid",
        (285, 0.55, 0.32),
        (300, 0.35, 0.6),
        (0.2, 0.08, 0.08),
        ("Globe", "Graffiti", "Italian"),
        gloss=0.85,
        stem=True,
    ),
    # packages (cartons and boxes)
    _Kind(
        "Milk",
        "package",
        "box",
        (210, 0.12, 0.96),
        (215, 0.75, 0.7),
        (0.07, 0.07, 0.2),
        ("Alpvale", "Dairyland", "Fjordmilk", "Meadow", "Norrmjolk", "Pastura", "Oatline"),
    ),
    _Kind(
        "Juice",
        "package",
        "box",
        (34, 0.75, 0.95),
        (110, 0.7, 0.6),
        (0.065, 0.095, 0.19),
        ("Sunpress", "Orchard", "Tropica", "Valley", "Grove"),
    ),
    _Kind(
        "Yoghurt",
        "package",
        "box",
        (330, 0.18, 0.96),
        (335, 0.6, 0.75),
        (0.07, 0.07, 0.14),
        ("Creamy", "Natural", "Greek", "Vanilla", "Berry"),
    ),
    _Kind(
        "Cereal",
        "package",
        "box",
        (44, 0.82, 0.9),
        (8, 0.8, 0.75),
        (0.19, 0.06, 0.27),
        ("Crunch", "Flakes", "Muesli", "Granola", "Puffs"),
    ),
    # cans
    _Kind(
        "Soda-Can",
        "can",
        "can",
        (356, 0.85, 0.8),
        (0, 0.0, 0.95),
        (0.066, 0.066, 0.122),
        ("Cola", "Zero", "Lime", "Cherry", "Ginger"),
    ),
    _Kind(
        "Soup-Can",
        "can",
        "can",
        (14, 0.7, 0.72),
        (45, 0.6, 0.95),
        (0.075, 0.075, 0.11),
        ("Tomato-Soup", "Lentil", "Chicken", "Pea", "Bean"),
    ),
    # bottles
    _Kind(
        "Water",
        "bottle",
        "bottle",
        (200, 0.35, 0.9),
        (205, 0.8, 0.65),
        (0.07, 0.07, 0.24),
        ("Spring", "Mineral", "Sparkling", "Alpine"),
    ),
    _Kind(
        "Juice-Bottle",
        "bottle",
        "bottle",
        (28, 0.8, 0.9),
        (120, 0.6, 0.5),
        (0.07, 0.07, 0.22),
        ("Apple-Juice", "Orange-Juice", "Mango-Juice", "Carrot-Juice"),
    ),
    # bags
    _Kind(
        "Chips",
        "bag",
        "bag",
        (50, 0.85, 0.95),
        (0, 0.8, 0.7),
        (0.2, 0.06, 0.27),
        ("Salted", "Paprika", "Sour-Cream", "Cheese", "Vinegar"),
    ),
    _Kind(
        "Coffee",
        "bag",
        "bag",
        (22, 0.5, 0.32),
        (35, 0.55, 0.85),
        (0.11, 0.07, 0.2),
        ("Dark", "Medium", "Espresso", "Decaf"),
    ),
)

_GLYPHS = ("circle", "triangle", "square", "diamond", "star", "cross", "ring", "bars")
_STICKER_HUES = (0.0, 55.0, 120.0, 210.0, 280.0, 30.0)


def _interleaved_kinds(families: Sequence[str]) -> tuple[_Kind, ...]:
    """Kinds of ``families`` ordered so that consecutive kinds come from different families."""
    queues = [[k for k in _KINDS if k.family == f] for f in FAMILIES if f in families]
    out: list[_Kind] = []
    while any(queues):
        for q in queues:
            if q:
                out.append(q.pop(0))
    return tuple(out)


def _slots(kinds: Sequence[_Kind]) -> list[tuple[int, int]]:
    """(kind index, variety) in fine-id order: two varieties of every kind first, then one per
    round."""
    slots = [(k, v) for k in range(len(kinds)) for v in (0, 1)]
    for v in range(2, VARIETIES_PER_KIND):
        slots.extend((k, v) for k in range(len(kinds)))
    return slots


def _hsv_rgb(h: float, s: float, v: float) -> np.ndarray:
    return np.array(
        colorsys.hsv_to_rgb((h % 360.0) / 360.0, min(max(s, 0.0), 1.0), min(max(v, 0.0), 1.0)),
        dtype=np.float32,
    )


def _smooth_noise(
    rng: np.random.Generator, grid: tuple[int, int], shape: tuple[int, int]
) -> np.ndarray:
    """Zero-mean, unit-ish low-frequency noise of ``shape`` (h, w) from a coarse random grid."""
    g = rng.standard_normal(grid).astype(np.float32)
    return cv2.resize(g, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


@dataclass(frozen=True)
class _Look:
    """Everything that fixes one fine class's appearance (class-level, before instance jitter)."""

    kind: _Kind
    variety: int
    name: str
    hsv: tuple[float, float, float]
    second_hsv: tuple[float, float, float]
    accent: tuple[float, float, float]  # rgb of text/glyphs
    band_pos: float  # label band centre (fraction of height) / blush amount for produce
    n_stripes: int
    glyph: int
    sticker_hue: float
    aspect: float  # width / height of the photo silhouette
    glyph_side: int  # -1 left, 1 right (coarse layout)
    mottle: float
    label_text: str


@lru_cache(maxsize=1024)
def _make_look(seed: int, kind_index: int, variety: int) -> _Look:
    kind = _KINDS[kind_index]
    rc = derive_rng(seed, "procedural", _VERSION, "coarse", kind.name)
    h0 = kind.hsv[0] + rc.uniform(-5, 5)
    s0 = float(np.clip(kind.hsv[1] + rc.uniform(-0.05, 0.05), 0, 1))
    v0 = float(np.clip(kind.hsv[2] + rc.uniform(-0.04, 0.04), 0, 1))
    sh = kind.second_hsv
    second0 = (sh[0] + rc.uniform(-6, 6), sh[1], sh[2])
    glyph_side = int(rc.choice([-1, 1]))
    mottle = float(rc.uniform(0.04, 0.09))
    ext = kind.extent
    if kind.shape in ("box", "bag", "bottle", "can"):
        aspect0 = max(ext[0], ext[1]) / ext[2]
    elif kind.shape == "capsule":
        aspect0 = ext[0] / ext[1]
    else:
        aspect0 = ext[0] / ext[2]
    aspect = aspect0 * rc.uniform(0.95, 1.05)

    # Fine attributes: slots of a product space, each pair of varieties differing in >= 2 of them.
    hue_offsets = (-15.0, -9.0, -3.0, 3.0, 9.0, 15.0)
    combos = list(
        itertools.product(range(len(hue_offsets)), range(4), range(4), range(len(_GLYPHS)))
    )
    order = rc.permutation(len(combos))
    chosen: list[tuple[int, ...]] = []
    for j in order:
        c = combos[j]
        if all(sum(a != b for a, b in zip(c, p, strict=False)) >= 2 for p in chosen):
            chosen.append(c)
            if len(chosen) == VARIETIES_PER_KIND:
                break
    hue_slot, band_slot, stripe_slot, glyph = chosen[variety]
    rf = derive_rng(seed, "procedural", _VERSION, "fine", kind.name, variety)
    hue = h0 + hue_offsets[hue_slot] + rf.uniform(-1.0, 1.0)
    sat = float(np.clip(s0 + rf.uniform(-0.04, 0.04), 0, 1))
    val = float(np.clip(v0 + rf.uniform(-0.04, 0.04), 0, 1))
    if kind.family in PRODUCE_FAMILIES:
        band_pos = (0.1, 0.35, 0.6, 0.85)[band_slot]  # blush amount
    else:
        band_pos = (0.22, 0.4, 0.58, 0.76)[band_slot]
    second = (second0[0] + rf.uniform(-4, 4), second0[1], second0[2])
    accent = (0.08, 0.08, 0.1) if v0 * (1 - 0.5 * s0) > 0.55 else (0.96, 0.96, 0.94)
    name = (
        kind.varieties[variety] if variety < len(kind.varieties) else f"{kind.name}-{variety + 1}"
    )
    return _Look(
        kind=kind,
        variety=variety,
        name=name,
        hsv=(hue, sat, val),
        second_hsv=second,
        accent=accent,
        band_pos=band_pos,
        n_stripes=stripe_slot,
        glyph=glyph,
        sticker_hue=_STICKER_HUES[glyph % len(_STICKER_HUES)],
        aspect=float(aspect),
        glyph_side=glyph_side,
        mottle=mottle,
        label_text=name.split("-")[0].upper()[:8],
    )


def _draw_glyph(img: np.ndarray, glyph: int, cx: float, cy: float, r: float, color) -> None:
    """Draw logo glyph ``glyph`` of radius ``r`` centred at (cx, cy), in place."""
    name = _GLYPHS[glyph % len(_GLYPHS)]
    c = (float(color[0]), float(color[1]), float(color[2]))
    sc = 16
    p = lambda pts: (np.asarray(pts, dtype=np.float64) * sc).astype(np.int32)  # noqa: E731
    ri = max(int(r * sc), 1)
    center = (int(cx * sc), int(cy * sc))
    kw = dict(lineType=cv2.LINE_AA, shift=4)
    if name == "circle":
        cv2.circle(img, center, ri, c, -1, **kw)
    elif name == "ring":
        cv2.circle(img, center, ri, c, max(1, int(r * 0.35)), **kw)
    elif name == "square":
        cv2.fillPoly(
            img,
            [
                p(
                    [
                        (cx - r * 0.8, cy - r * 0.8),
                        (cx + r * 0.8, cy - r * 0.8),
                        (cx + r * 0.8, cy + r * 0.8),
                        (cx - r * 0.8, cy + r * 0.8),
                    ]
                )
            ],
            c,
            **kw,
        )
    elif name == "diamond":
        cv2.fillPoly(img, [p([(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)])], c, **kw)
    elif name == "triangle":
        cv2.fillPoly(
            img,
            [p([(cx, cy - r), (cx + r * 0.9, cy + r * 0.7), (cx - r * 0.9, cy + r * 0.7)])],
            c,
            **kw,
        )
    elif name == "star":
        ang = np.arange(10) * np.pi / 5 - np.pi / 2
        rad = np.where(np.arange(10) % 2 == 0, r, r * 0.45)
        cv2.fillPoly(
            img, [p(np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], 1))], c, **kw
        )
    elif name == "cross":
        t = r * 0.33
        cv2.fillPoly(
            img,
            [p([(cx - t, cy - r), (cx + t, cy - r), (cx + t, cy + r), (cx - t, cy + r)])],
            c,
            **kw,
        )
        cv2.fillPoly(
            img,
            [p([(cx - r, cy - t), (cx + r, cy - t), (cx + r, cy + t), (cx - r, cy + t)])],
            c,
            **kw,
        )
    else:  # bars
        t = r * 0.22
        for dx in (-0.6, 0.0, 0.6):
            x = cx + dx * r
            cv2.fillPoly(
                img,
                [p([(x - t, cy - r), (x + t, cy - r), (x + t, cy + r), (x - t, cy + r)])],
                c,
                **kw,
            )


def _jittered(look: _Look, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Instance colours: base and second colour with small hue/saturation/brightness jitter."""
    dh, ds, dv = rng.uniform(-2.5, 2.5), rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)
    h, s, v = look.hsv
    base = _hsv_rgb(h + dh, s + ds, v + dv)
    h2, s2, v2 = look.second_hsv
    second = _hsv_rgb(h2 + dh, s2 + ds, v2 + dv)
    return base, second


def _skin_art(look: _Look, rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Produce skin: base colour, mottling, blush, streaks, speckles, sticker. float32 [0,1]."""
    base, second = _jittered(look, rng)
    n1 = _smooth_noise(rng, (5, 9), (h, w))
    img = base[None, None, :] * (1.0 + look.mottle * n1[..., None])
    n2 = _smooth_noise(rng, (4, 6), (h, w))
    blush = look.band_pos
    m = 1.0 / (1.0 + np.exp(-3.0 * (n2 + 2.4 * (blush - 0.5))))
    m *= 0.25 + 0.75 * blush
    img = img * (1.0 - m[..., None]) + second[None, None, :] * m[..., None]
    if look.kind.streaky and look.n_stripes > 0:
        n_streaks = 4 + 3 * look.n_stripes
        x = np.linspace(0, 2 * np.pi * n_streaks, w, endpoint=False, dtype=np.float32)
        s = (0.5 + 0.5 * np.cos(x + rng.uniform(0, 2 * np.pi) + 0.4 * n1)) ** 3
        dark = second * 0.75
        img = img * (1 - 0.45 * s[..., None]) + dark[None, None, :] * (0.45 * s[..., None])
    # on non-streaky produce the stripe slot sets the speckle density instead
    density = (
        look.kind.speckle * (0.6 + 0.35 * look.n_stripes)
        if not look.kind.streaky
        else look.kind.speckle
    )
    n_dots = int(density * h * w / 300)
    if n_dots:
        ys = rng.integers(0, h, n_dots)
        xs = rng.integers(0, w, n_dots)
        tone = 1.25 if look.hsv[2] < 0.6 else 0.7
        img[ys, xs] *= tone
        r = max(1, h // 110)
        if r > 1 or h >= 96:
            img[np.minimum(ys + 1, h - 1), xs] *= tone
            img[ys, np.minimum(xs + 1, w - 1)] *= tone
    if look.kind.sticker:
        cy = rng.uniform(0.35, 0.6) * h
        cx = rng.uniform(0.2, 0.3) * w if rng.random() < 0.5 else rng.uniform(0.7, 0.8) * w
        rr = 0.09 * h
        sticker = _hsv_rgb(look.sticker_hue, 0.75, 0.9)
        cv2.ellipse(
            img,
            (int(cx * 16), int(cy * 16)),
            (int(rr * 16 * 1.3), int(rr * 16)),
            0,
            0,
            360,
            tuple(float(c) for c in sticker),
            -1,
            cv2.LINE_AA,
            4,
        )
        _draw_glyph(img, look.glyph, cx, cy, rr * 0.55, (0.05, 0.05, 0.05))
    return np.clip(img, 0.0, 1.0)


def _luma(rgb: np.ndarray) -> float:
    return float(0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2])


def _contrasting(preferred: np.ndarray, ground: np.ndarray) -> np.ndarray:
    """``preferred`` if it stands out on ``ground``, else near-black or near-white."""
    if abs(_luma(preferred) - _luma(ground)) > 0.3:
        return np.asarray(preferred, np.float32)
    return (
        np.array([0.07, 0.07, 0.09], np.float32)
        if _luma(ground) > 0.5
        else np.array([0.97, 0.97, 0.95], np.float32)
    )


def _label_face(
    look: _Look, rng: np.random.Generator, h: int, w: int, base: np.ndarray, second: np.ndarray
) -> np.ndarray:
    """One printed face of a package: band, stripes, logo glyph badge and name. float32 [0,1]."""
    img = np.empty((h, w, 3), np.float32)
    img[:] = base
    dy = rng.uniform(-0.02, 0.02) * h  # print/registration offset
    bc = look.band_pos * h + dy
    bh = 0.2 * h
    img[max(0, int(bc - bh / 2)) : max(0, int(bc + bh / 2))] = second
    # stripe count: thin accent stripes in the bottom part
    stripe_col = second * 0.7 + 0.3 * np.asarray(look.accent, np.float32)
    y_top = (0.88 if look.band_pos < 0.5 else 0.08) * h
    for k in range(look.n_stripes):
        y = int(
            y_top
            + (k - (look.n_stripes - 1) / 2) * 0.045 * h * (1 if look.band_pos < 0.5 else -1)
            + dy
        )
        t = max(1, int(0.018 * h))
        img[max(0, y - t) : max(0, y + t)] = stripe_col
    # logo badge: a disc in a fixed (coarse) place, glyph (fine) inside
    gy = (look.band_pos + (0.3 if look.band_pos < 0.5 else -0.3)) * h + dy
    gx = (0.5 + 0.27 * look.glyph_side) * w
    gr = 0.13 * min(h, w * 1.6)
    badge = base * 0.5 + 0.5
    cv2.circle(
        img,
        (int(gx * 16), int(gy * 16)),
        int(gr * 16),
        tuple(float(c) for c in badge),
        -1,
        cv2.LINE_AA,
        4,
    )
    _draw_glyph(img, look.glyph, gx, gy, gr * 0.7, _contrasting(second * 0.85, badge))
    # the name printed in the band
    text = look.label_text
    font = cv2.FONT_HERSHEY_DUPLEX
    (tw, th), _ = cv2.getTextSize(text, font, 1.0, 2)
    scale = min(0.8 * w / max(tw, 1), 0.55 * bh / max(th, 1))
    if scale * th >= 4:
        thick = max(1, int(round(scale * 1.6)))
        org = (int(0.5 * w - 0.5 * tw * scale), int(bc + 0.5 * th * scale))
        tc = _contrasting(base, second)
        ink = np.zeros((h, w), np.uint8)  # putText draws on 8-bit images only
        cv2.putText(ink, text, org, font, scale, 255, thick, cv2.LINE_AA)
        a = ink.astype(np.float32)[..., None] * (1.0 / 255.0)
        img = img * (1.0 - a) + tc * a
    return img


def _art(look: _Look, rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """The surface art of one instance at (h, w), float32 RGB in [0, 1] (no lighting, no
    background)."""
    kind = look.kind
    if kind.family in PRODUCE_FAMILIES:
        return _skin_art(look, rng, h, w)
    base, second = _jittered(look, rng)
    if kind.shape in ("can", "bottle"):
        # wraps around a cylinder: the face is printed twice around the circumference
        half = max(2, w // 2)
        if kind.shape == "bottle":
            img = np.empty((h, w, 3), np.float32)
            img[:] = base * 0.85 + 0.15
            y0, y1 = int(0.32 * h), int(0.8 * h)
            face = _label_face(
                look, rng, max(2, y1 - y0), half, _hsv_rgb(look.hsv[0], 0.08, 0.97), second
            )
            img[y0:y1, :half] = face
            img[y0:y1, half : 2 * half] = face
        else:
            face = _label_face(look, rng, h, half, base, second)
            img = np.concatenate([face, face], axis=1)
            if img.shape[1] < w:
                img = np.concatenate([img, face[:, : w - img.shape[1]]], axis=1)
        img = img[:, :w]
    else:
        img = _label_face(look, rng, h, w, base, second)
    wear = _smooth_noise(rng, (8, 8), (h, w)) * 0.02
    return np.clip(img * (1.0 + wear[..., None]), 0.0, 1.0)


@lru_cache(maxsize=64)
def _sphere_grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    v, u = np.meshgrid(
        np.linspace(-1, 1, h, dtype=np.float32),
        np.linspace(-1, 1, w, dtype=np.float32),
        indexing="ij",
    )
    return u, v


def _background(rng: np.random.Generator, s: int) -> np.ndarray:
    """A class-independent backdrop: two-tone shelf/table gradient with texture."""
    c1 = _hsv_rgb(rng.uniform(0, 360), rng.uniform(0.0, 0.35), rng.uniform(0.3, 0.92))
    c2 = _hsv_rgb(rng.uniform(0, 360), rng.uniform(0.0, 0.35), rng.uniform(0.25, 0.9))
    t = np.linspace(0, 1, s, dtype=np.float32)
    split = rng.uniform(0.45, 0.85)
    g = 1.0 / (1.0 + np.exp(-(t - split) * rng.uniform(10, 60)))
    bg = c1[None, None, :] * (1 - g[:, None, None]) + c2[None, None, :] * g[:, None, None]
    bg = bg * (1.0 + 0.06 * _smooth_noise(rng, (6, 6), (s, s))[..., None])
    return np.broadcast_to(bg, (s, s, 3)).astype(np.float32)


class ProceduralGrocery:
    """Seeded generator of product photos and item textures for ``n_classes`` grocery classes.

    ``families`` restricts the classes to some families (e.g. ``("fruit", "vegetable")`` for the
    produce-only ``lab`` layout); a (kind, variety) keeps its appearance under any filter.
    """

    def __init__(
        self, n_classes: int = 40, seed: int = 0, families: Sequence[str] | None = None
    ) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise FiascoError(f"procedural seed must be a non-negative integer, got {seed!r}")
        fams = tuple(FAMILIES) if families is None else tuple(families)
        bad = [f for f in fams if f not in FAMILIES]
        if bad or not fams:
            raise FiascoError(
                f"unknown procedural families {bad or fams!r}; known: {', '.join(FAMILIES)}"
            )
        self._kinds = _interleaved_kinds(fams)
        slots = _slots(self._kinds)
        if (
            isinstance(n_classes, bool)
            or not isinstance(n_classes, (int, np.integer))
            or not 1 <= n_classes <= len(slots)
        ):
            raise FiascoError(
                f"n_classes must be an integer in [1, {len(slots)}] for families "
                f"{', '.join(fams)}, got {n_classes!r}"
            )
        self.n_classes = int(n_classes)
        self.seed = int(seed)
        self.families = fams
        self._slots = slots[: self.n_classes]
        coarse_of_kind: dict[int, int] = {}
        classes = []
        for fid, (k, _v) in enumerate(self._slots):
            cid = coarse_of_kind.setdefault(k, len(coarse_of_kind))
            kind = self._kinds[k]
            look = self._look(fid)
            classes.append(
                ClassInfo(
                    fid,
                    f"{kind.name}/{look.name}",
                    cid,
                    kind.name,
                    kind.shape,
                    kind.family,
                    kind.extent,
                )
            )
        self.classes: tuple[ClassInfo, ...] = tuple(classes)
        self.coarse_names: tuple[str, ...] = tuple(self._kinds[k].name for k in coarse_of_kind)
        self.class_names: tuple[str, ...] = tuple(c.name for c in classes)
        self.n_coarse = len(self.coarse_names)

    def __repr__(self) -> str:
        return (
            f"ProceduralGrocery(n_classes={self.n_classes}, seed={self.seed}, "
            f"families={self.families})"
        )

    @property
    def coarse_labels(self) -> np.ndarray:
        """Coarse id of every fine id."""
        return np.array([c.coarse_id for c in self.classes], dtype=np.int64)

    def produce_ids(self) -> np.ndarray:
        """Fine ids of the fruit and vegetable classes (for the produce-only ``lab`` layout)."""
        return np.array(
            [c.fine_id for c in self.classes if c.family in PRODUCE_FAMILIES], dtype=np.int64
        )

    def _check_fine(self, fine_id: int) -> int:
        if (
            isinstance(fine_id, bool)
            or not isinstance(fine_id, (int, np.integer))
            or not 0 <= fine_id < self.n_classes
        ):
            raise FiascoError(
                f"fine_id must be an integer in [0, {self.n_classes}), got {fine_id!r}"
            )
        return int(fine_id)

    @staticmethod
    def _check_instance(instance: int) -> int:
        if (
            isinstance(instance, bool)
            or not isinstance(instance, (int, np.integer))
            or instance < 0
        ):
            raise FiascoError(f"instance must be a non-negative integer, got {instance!r}")
        return int(instance)

    def _look(self, fine_id: int) -> _Look:
        k, v = self._slots[fine_id]
        return _make_look(self.seed, _KINDS.index(self._kinds[k]), v)

    def _rng(self, fine_id: int, instance: int, stream: str) -> np.random.Generator:
        look = self._look(fine_id)
        return derive_rng(
            self.seed, "procedural", _VERSION, stream, look.kind.name, look.variety, instance
        )

    def palette(self, fine_id: int) -> dict[str, tuple[float, ...]]:
        """Class colours (RGB in [0, 1]) for untextured item parts: ``base``, ``second``,
        ``accent``, ``cap``."""
        look = self._look(self._check_fine(fine_id))
        return {
            "base": tuple(float(x) for x in _hsv_rgb(*look.hsv)),
            "second": tuple(float(x) for x in _hsv_rgb(*look.second_hsv)),
            "accent": tuple(float(x) for x in look.accent),
            "cap": tuple(float(x) for x in _hsv_rgb(look.sticker_hue, 0.7, 0.75)),
        }

    def texture(
        self, fine_id: int, instance: int, size: tuple[int, int] = (256, 256)
    ) -> np.ndarray:
        """The surface/label art of one instance, uint8 ``(h, w, 3)``, to wrap on its MuJoCo item.

        Cans and bottles: the width runs around the circumference. Boxes and bags: the front face.
        Produce: the skin. Same art as in :meth:`image` (which adds viewpoint, light, background).
        """
        fid = self._check_fine(fine_id)
        inst = self._check_instance(instance)
        try:
            h, w = (int(size[0]), int(size[1]))
        except (TypeError, ValueError, IndexError) as exc:
            raise FiascoError(f"texture size must be (height, width), got {size!r}") from exc
        if not (8 <= h <= 4096 and 8 <= w <= 4096):
            raise FiascoError(f"texture size must be within 8..4096 pixels per side, got {size!r}")
        art = _art(self._look(fid), self._rng(fid, inst, "art"), h, w)
        return (art * 255.0 + 0.5).astype(np.uint8)

    def image(self, fine_id: int, instance: int, size: int = 128) -> np.ndarray:
        """A photo of one instance: the product on a background, uint8 ``(size, size, 3)`` RGB."""
        fid = self._check_fine(fine_id)
        inst = self._check_instance(instance)
        if (
            isinstance(size, bool)
            or not isinstance(size, (int, np.integer))
            or not 16 <= size <= 2048
        ):
            raise FiascoError(f"image size must be an integer in [16, 2048], got {size!r}")
        s = int(size)
        look = self._look(fid)
        shape = look.kind.shape
        rng = self._rng(fid, inst, "photo")

        # silhouette size (pixels): the long side covers 55-85 % of the frame
        long_side = s * rng.uniform(0.55, 0.85)
        aspect = look.aspect * rng.uniform(0.96, 1.04)
        if aspect >= 1:
            pw, ph = long_side, long_side / aspect
        else:
            pw, ph = long_side * aspect, long_side
        pw, ph = max(6, int(pw)), max(6, int(ph))
        wraps = shape in ("can", "bottle", "sphere", "ellipsoid", "capsule")
        aw = 2 * pw if wraps else pw
        art = _art(look, self._rng(fid, inst, "art"), ph, aw)
        if wraps:
            off = int(rng.integers(0, aw))
            art = np.take(art, (np.arange(pw) + off) % aw, axis=1)
        u, v = _sphere_grid(ph, pw)
        # curvature: foreshorten the art towards the silhouette edge
        if shape in ("can", "bottle", "capsule", "sphere", "ellipsoid", "bag"):
            k = 1.0 if shape != "bag" else 0.4
            xs = (np.arcsin(np.clip(u, -0.999, 0.999) * k) / np.arcsin(k) * 0.5 + 0.5) * (pw - 1)
            ys = (v * 0.5 + 0.5) * (ph - 1)
            if shape in ("sphere", "ellipsoid"):
                ys = (np.arcsin(np.clip(v, -0.999, 0.999)) / (np.pi / 2) * 0.5 + 0.5) * (ph - 1)
            art = cv2.remap(
                art,
                xs.astype(np.float32),
                ys.astype(np.float32),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REFLECT,
            )

        # lighting on the surface
        light = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.8, 0.1), 1.0], np.float32)
        light /= np.linalg.norm(light)
        if shape in ("sphere", "ellipsoid"):
            nz = np.sqrt(np.clip(1 - u * u - v * v, 0, 1))
            nx, ny = u, v
        elif shape in ("can", "bottle", "capsule"):
            nz = np.sqrt(np.clip(1 - u * u, 0, 1))
            nx, ny = u, np.zeros_like(u)
        elif shape == "bag":
            crinkle = _smooth_noise(rng, (5, 4), (ph, pw)) * 0.25
            nx = np.clip(0.6 * u + crinkle, -1, 1)
            ny = 0.3 * crinkle
            nz = np.sqrt(np.clip(1 - nx * nx - ny * ny, 0, 1))
        else:
            nx, ny, nz = 0.08 * u, 0.08 * v, np.ones_like(u)
        lam = np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0, 1)
        ambient = rng.uniform(0.35, 0.55)
        shade = ambient + (1 - ambient) * lam
        gloss = (
            look.kind.gloss
            if look.kind.family in PRODUCE_FAMILIES
            else (0.9 if shape == "can" else 0.35)
        )
        spec = gloss * 0.6 * lam**24
        obj = art * shade[..., None] + spec[..., None]

        mask = np.zeros((ph, pw), np.float32)
        self._draw_silhouette(mask, obj, shape, look, rng, ph, pw)
        patch = np.concatenate([obj, mask[..., None]], axis=2)

        angle = (
            rng.uniform(-180, 180) if look.kind.family in PRODUCE_FAMILIES else rng.uniform(-14, 14)
        )
        cx = s / 2 + rng.uniform(-0.12, 0.12) * s
        cy = s / 2 + rng.uniform(-0.12, 0.12) * s
        m = cv2.getRotationMatrix2D((pw / 2, ph / 2), angle, 1.0)
        m[:, 2] += (cx - pw / 2, cy - ph / 2)
        warped = cv2.warpAffine(patch, m, (s, s), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0, 0))
        alpha = warped[..., 3:4]

        bg = _background(rng, s)
        shadow = cv2.GaussianBlur(alpha[..., 0], (0, 0), sigmaX=max(1.0, s * 0.03))
        sh_m = np.array(
            [[1, 0, s * rng.uniform(0.01, 0.05)], [0, 1, s * rng.uniform(0.02, 0.06)]], np.float32
        )
        shadow = cv2.warpAffine(shadow, sh_m, (s, s))
        bg = bg * (1.0 - 0.4 * shadow[..., None])
        out = bg * (1.0 - alpha) + warped[..., :3] * alpha

        gain = rng.uniform(0.75, 1.2) * rng.uniform(0.93, 1.07, size=3).astype(np.float32)
        out = out * gain + rng.uniform(-0.04, 0.04)
        if rng.random() < 0.35:
            out = cv2.GaussianBlur(out, (0, 0), sigmaX=rng.uniform(0.5, 1.1))
        out = out + rng.normal(0, rng.uniform(0.005, 0.025), size=out.shape).astype(np.float32)
        return (np.clip(out, 0, 1) * 255.0 + 0.5).astype(np.uint8)

    @staticmethod
    def _draw_silhouette(
        mask: np.ndarray,
        obj: np.ndarray,
        shape: str,
        look: _Look,
        rng: np.random.Generator,
        ph: int,
        pw: int,
    ) -> None:
        """Fill ``mask`` with the shape's outline and paint shape details (rims, caps, stems) on
        ``obj``."""
        sc = 16
        aa = dict(lineType=cv2.LINE_AA, shift=4)
        P = lambda pts: (np.asarray(pts, dtype=np.float64) * sc).astype(np.int32)  # noqa: E731
        if shape in ("sphere", "ellipsoid"):
            cv2.ellipse(
                mask,
                (int(pw / 2 * sc), int(ph / 2 * sc)),
                (int((pw / 2 - 0.5) * sc), int((ph / 2 - 0.5) * sc)),
                0,
                0,
                360,
                1.0,
                -1,
                **aa,
            )
            if look.kind.stem:
                stem = (0.3, 0.22, 0.1)
                cv2.line(
                    obj,
                    (int(pw / 2), int(ph * 0.12)),
                    (int(pw / 2 + pw * 0.05), 0),
                    stem,
                    max(1, pw // 30),
                    cv2.LINE_AA,
                )
        elif shape == "capsule":
            r = ph / 2
            cv2.rectangle(mask, (int(r), 0), (int(pw - r), ph - 1), 1.0, -1)
            cv2.circle(mask, (int(r * sc), int(r * sc)), int(r * sc), 1.0, -1, **aa)
            cv2.circle(mask, (int((pw - r) * sc), int(r * sc)), int(r * sc), 1.0, -1, **aa)
        elif shape == "can":
            ry = max(1.0, ph * 0.06)
            mask[int(ry) : ph - int(ry)] = 1.0
            for yc in (ry, ph - 1 - ry):
                cv2.ellipse(
                    mask,
                    (int(pw / 2 * sc), int(yc * sc)),
                    (int((pw / 2 - 0.5) * sc), int(ry * sc)),
                    0,
                    0,
                    360,
                    1.0,
                    -1,
                    **aa,
                )
            rim = np.array([0.75, 0.75, 0.78], np.float32)
            obj[: int(2 * ry)] = obj[: int(2 * ry)] * 0.3 + rim * 0.7
            obj[ph - int(1.2 * ry) :] = obj[ph - int(1.2 * ry) :] * 0.5 + rim * 0.5 * 0.8
        elif shape == "bottle":
            neck_w, shoulder = pw * 0.36, ph * 0.28
            cap_h = ph * 0.09
            body = [
                (0, ph - 1),
                (0, shoulder + pw * 0.3),
                (pw / 2 - neck_w / 2, shoulder),
                (pw / 2 - neck_w / 2, cap_h),
                (pw / 2 + neck_w / 2, cap_h),
                (pw / 2 + neck_w / 2, shoulder),
                (pw - 1, shoulder + pw * 0.3),
                (pw - 1, ph - 1),
            ]
            cv2.fillPoly(mask, [P(body)], 1.0, **aa)
            cap = [
                (pw / 2 - neck_w * 0.6, 0),
                (pw / 2 + neck_w * 0.6, 0),
                (pw / 2 + neck_w * 0.6, cap_h + 1),
                (pw / 2 - neck_w * 0.6, cap_h + 1),
            ]
            cv2.fillPoly(mask, [P(cap)], 1.0, **aa)
            cap_col = _hsv_rgb(look.sticker_hue, 0.7, 0.75)
            obj[: int(cap_h + 1)] = cap_col * (
                0.7 + 0.3 * obj[: int(cap_h + 1)].mean(axis=2, keepdims=True)
            )
        elif shape == "bag":
            teeth = max(4, pw // 8)
            top = [(i * pw / teeth, (ph * 0.03 if i % 2 else ph * 0.07)) for i in range(teeth + 1)]
            side_bulge = pw * 0.03
            outline = top + [
                (pw - 1 - side_bulge, ph * 0.5),
                (pw - 1, ph - 1),
                (0, ph - 1),
                (side_bulge, ph * 0.5),
            ]
            cv2.fillPoly(mask, [P(outline)], 1.0, **aa)
            obj[: int(ph * 0.1)] *= 0.85
        else:  # box: front face plus a glimpse of the top
            cv2.rectangle(mask, (0, 0), (pw - 1, ph - 1), 1.0, -1)
            top_h = int(ph * rng.uniform(0.0, 0.07))
            if top_h > 0:
                obj[:top_h] *= 0.78

    def dataset(
        self, split: str, n_per_class: int, size: int = 128, fine_ids: Sequence[int] | None = None
    ) -> ProceduralImages:
        """``n_per_class`` photos per class; train/val/test draw disjoint instance index ranges."""
        return ProceduralImages(self, split, n_per_class, size, fine_ids)


class ProceduralImages(LabelledImages):
    """Photos of a :class:`ProceduralGrocery`, generated on demand (no files)."""

    def __init__(
        self,
        generator: ProceduralGrocery,
        split: str,
        n_per_class: int,
        size: int = 128,
        fine_ids: Sequence[int] | None = None,
    ) -> None:
        if split not in SPLIT_OFFSETS:
            raise FiascoError(
                f"unknown procedural split {split!r}; known: {', '.join(SPLIT_OFFSETS)}"
            )
        if (
            isinstance(n_per_class, bool)
            or not isinstance(n_per_class, (int, np.integer))
            or not 1 <= n_per_class <= INSTANCES_PER_SPLIT
        ):
            raise FiascoError(
                f"n_per_class must be an integer in [1, {INSTANCES_PER_SPLIT}], got {n_per_class!r}"
            )
        if (
            isinstance(size, bool)
            or not isinstance(size, (int, np.integer))
            or not 16 <= size <= 2048
        ):
            raise FiascoError(f"image size must be an integer in [16, 2048], got {size!r}")
        ids = (
            np.arange(generator.n_classes)
            if fine_ids is None
            else np.asarray(fine_ids, dtype=np.int64).reshape(-1)
        )
        if (
            ids.size == 0
            or ids.min() < 0
            or ids.max() >= generator.n_classes
            or np.unique(ids).size != ids.size
        ):
            raise FiascoError(f"fine_ids must be distinct ids in [0, {generator.n_classes})")
        self.generator = generator
        self.split = split
        self.n_per_class = int(n_per_class)
        self.size = int(size)
        self.fine_ids = ids
        labels = np.repeat(ids, self.n_per_class)
        self.instances = SPLIT_OFFSETS[split] + np.tile(np.arange(self.n_per_class), ids.size)
        sel = "all" if fine_ids is None else ",".join(map(str, ids.tolist()))
        key = (
            f"procedural-{_VERSION}:seed={generator.seed}:n={generator.n_classes}:"
            f"families={'+'.join(generator.families)}:split={split}:per_class={self.n_per_class}:"
            f"size={self.size}:ids={sel}"
        )
        super().__init__(
            labels,
            generator.coarse_labels[labels],
            generator.class_names,
            generator.coarse_names,
            key,
        )

    def _load(self, i: int) -> np.ndarray:
        return self.generator.image(int(self.labels[i]), int(self.instances[i]), self.size)
