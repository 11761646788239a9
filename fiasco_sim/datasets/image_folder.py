"""An image folder: ``root/<class name>/*.jpg|png``, classes sorted by name (as torchvision)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from fiasco_sim.datasets.base import FileImages
from fiasco_sim.errors import FiascoError, MissingResourceError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")


def load_image_folder(
    root: str | os.PathLike[str], coarse_of: dict[str, str] | None = None
) -> FileImages:
    """One class per sub-folder. ``coarse_of`` maps class name -> coarse name (default: its own)."""
    base = Path(root).expanduser()
    if not base.is_dir():
        raise MissingResourceError(f"image folder not found: {base}")
    class_dirs = sorted(d for d in base.iterdir() if d.is_dir() and not d.name.startswith("."))
    class_names = [d.name for d in class_dirs]
    if not class_names:
        raise FiascoError(f"image folder {base} has no class sub-folders")
    coarse_map = {n: n for n in class_names} if coarse_of is None else dict(coarse_of)
    missing = [n for n in class_names if n not in coarse_map]
    if missing:
        raise FiascoError(f"coarse_of has no coarse class for {', '.join(missing[:5])}")
    coarse_names = sorted({coarse_map[n] for n in class_names})
    coarse_id = {n: i for i, n in enumerate(coarse_names)}
    paths, labels, coarse = [], [], []
    for fid, d in enumerate(class_dirs):
        files = sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
        paths.extend(files)
        labels.extend([fid] * len(files))
        coarse.extend([coarse_id[coarse_map[d.name]]] * len(files))
    if not paths:
        raise FiascoError(f"image folder {base} has no .jpg/.png images in its class folders")
    digest = hashlib.sha256(
        "\n".join(str(p.relative_to(base)) for p in paths).encode()
    ).hexdigest()[:16]
    return FileImages(
        paths, labels, coarse, class_names, coarse_names, f"image_folder:{base.resolve()}:{digest}"
    )
