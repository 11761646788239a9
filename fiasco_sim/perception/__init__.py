"""Perception: backbones (ImageNet CNN features), feature banks, detectors, camera crops."""
