"""Save a contact sheet of procedural grocery classes: rows = fine classes, columns = instances.

Usage: .venv/bin/python scripts/procedural_contact_sheet.py [out.png] [--seed 0]
The last column of each row is the class's surface texture (what the MuJoCo item wears).
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
from PIL import Image

from fiasco_sim.datasets.procedural import ProceduralGrocery
from fiasco_sim.storage import atomic_path

KINDS = ("Apple", "Milk", "Soda-Can", "Melon", "Chips", "Water")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="docs/procedural_classes.png")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tile", type=int, default=64)
    ap.add_argument("--instances", type=int, default=5)
    ap.add_argument("--per-kind", type=int, default=3)
    args = ap.parse_args()
    gen = ProceduralGrocery(120, seed=args.seed)
    t = args.tile
    rows = []
    for kind in KINDS:
        ids = [c.fine_id for c in gen.classes if c.coarse_name == kind][: args.per_kind]
        for fid in ids:
            tiles = [gen.image(fid, i, t) for i in range(args.instances)]
            tiles.append(gen.texture(fid, 0, (t, t)))
            label = np.full((t, 2 * t, 3), 255, np.uint8)
            name = gen.classes[fid].name
            for k, part in enumerate(name.split("/")):
                cv2.putText(
                    label,
                    part,
                    (4, 24 + 22 * k),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.45,
                    (0, 0, 0),
                    1,
                    cv2.LINE_AA,
                )
            rows.append(np.concatenate([label] + tiles, axis=1))
        rows.append(np.full((4, rows[-1].shape[1], 3), 255, np.uint8))
    sheet = np.concatenate(rows[:-1], axis=0)
    # a 256-colour palette keeps the noisy photos small as PNG
    small = Image.fromarray(sheet).quantize(
        colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
    )
    with atomic_path(args.out) as tmp:
        small.save(tmp, format="PNG", optimize=True)
        tmp.chmod(0o644)
    print(f"wrote {args.out} ({sheet.shape[1]}x{sheet.shape[0]})")


if __name__ == "__main__":
    main()
