"""The bags of a many-bags command: bag paths as given, and folders of bags opened into their bags."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path


def is_bag_folder(path: Path) -> bool:
    """A folder with a metadata.yaml (a rosbag2 bag, maybe a damaged one)."""
    return path.is_dir() and (path / 'metadata.yaml').is_file()


def is_folder_of_bags(path: Path) -> bool:
    """A folder that is not a bag and holds at least one bag folder."""
    if not path.is_dir() or is_bag_folder(path):
        return False
    try:
        return any(is_bag_folder(child) for child in path.iterdir())
    except OSError:
        return False


def expand(inputs: Sequence[str]) -> list[str]:
    """Every bag of `inputs` in order: a folder of bags stands for its sub-folders in name order (each one a
    row, a bag or not; hidden ones and files skipped), anything else for itself."""
    bags: list[str] = []
    for text in inputs:
        path = Path(text)
        if is_folder_of_bags(path):
            names = sorted(p.name for p in path.iterdir() if p.is_dir() and not p.name.startswith('.'))
            bags.extend(os.path.join(text, name) for name in names)
        else:
            bags.append(text)
    return bags
