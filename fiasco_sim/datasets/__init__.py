"""Datasets: Grocery Store, CIFAR-100, image folders and procedural grocery classes."""
