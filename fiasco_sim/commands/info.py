"""``fiasco-sim info``: package versions, the active GL backend and renderer, thread settings."""

from __future__ import annotations

import argparse
import json
import os
from importlib import metadata
from typing import TypedDict

PACKAGES = (
    "fiasco-sim",
    "mujoco",
    "dm-control",
    "ompl",
    "torch",
    "torchvision",
    "numpy",
    "scikit-learn",
)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "info",
        help="versions, GL backend and renderer, threads",
        description="Print package versions, the OpenGL backend MuJoCo renders "
        "with (and its vendor/renderer strings), and thread settings.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=_info)


class ThreadInfo(TypedDict):
    """The thread settings ``fiasco-sim info`` reports."""

    fiasco_threads: int
    torch: int | None
    LP_NUM_THREADS: str | None
    OMP_NUM_THREADS: str | None
    cpu_count: int | None
    cpus_usable: int


class Info(TypedDict):
    """Everything ``fiasco-sim info`` reports."""

    versions: dict[str, str | None]
    gl: dict[str, object]
    threads: ThreadInfo


def collect_info() -> Info:
    """Everything ``fiasco-sim info`` reports, as plain data."""
    from fiasco_sim.gl import gl_info
    from fiasco_sim.settings import default_threads

    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    gl = gl_info()
    try:
        import torch

        torch_threads: int | None = torch.get_num_threads()
    except ImportError:
        torch_threads = None
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count() or 1
    return {
        "versions": versions,
        "gl": dict[str, object](gl),
        "threads": {
            "fiasco_threads": default_threads(),
            "torch": torch_threads,
            "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "cpu_count": os.cpu_count(),
            "cpus_usable": usable,
        },
    }


def _info(args: argparse.Namespace) -> int:
    info = collect_info()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    rows: list[tuple[str, object]] = [
        (name, version or "not installed") for name, version in info["versions"].items()
    ]
    gl = info["gl"]
    rows += [
        ("GL backend (MUJOCO_GL)", gl["backend"]),
        ("PYOPENGL_PLATFORM", gl["pyopengl_platform"] or "-"),
        ("GL vendor", gl["vendor"] or "-"),
        ("GL renderer", gl["renderer"] or "-"),
        ("GL version", gl["version"] or "-"),
    ]
    if "error" in gl:
        rows.append(("GL error", gl["error"]))
    t = info["threads"]
    rows += [
        ("threads (FIASCO_THREADS)", str(t["fiasco_threads"])),
        ("torch threads", str(t["torch"])),
        ("LP_NUM_THREADS", t["LP_NUM_THREADS"] or "-"),
        ("OMP_NUM_THREADS", t["OMP_NUM_THREADS"] or "-"),
        ("CPUs (usable / total)", f"{t['cpus_usable']} / {t['cpu_count']}"),
    ]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0
