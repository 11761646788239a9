"""Datasets: Grocery Store, CIFAR-100, image folders and procedural grocery classes."""

from fiasco_sim.datasets.base import (
    ArrayImages,
    ConcatImages,
    FileImages,
    LabelledImages,
    SubsetImages,
    read_rgb,
)
from fiasco_sim.datasets.cifar import load_cifar100
from fiasco_sim.datasets.grocery import GroceryImages, load_grocery
from fiasco_sim.datasets.image_folder import load_image_folder
from fiasco_sim.datasets.procedural import ClassInfo, ProceduralGrocery, ProceduralImages
from fiasco_sim.datasets.registry import DATASET_NAMES, load_dataset
from fiasco_sim.datasets.splits import (
    holdout_validation,
    paper_split,
    split_dataset,
    stratified_split,
)

__all__ = [
    "ArrayImages",
    "ClassInfo",
    "ConcatImages",
    "DATASET_NAMES",
    "FileImages",
    "GroceryImages",
    "LabelledImages",
    "ProceduralGrocery",
    "ProceduralImages",
    "SubsetImages",
    "holdout_validation",
    "load_cifar100",
    "load_dataset",
    "load_grocery",
    "load_image_folder",
    "paper_split",
    "read_rgb",
    "split_dataset",
    "stratified_split",
]
