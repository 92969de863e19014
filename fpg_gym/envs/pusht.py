"""Deprecated import path, kept for one release: use :mod:`fpg_gym.tasks.pusht.env`."""

from importlib import import_module
from typing import Any


def __getattr__(name: str) -> Any:
    return getattr(import_module("fpg_gym.tasks.pusht.env"), name)
