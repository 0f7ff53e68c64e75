"""Type aliases shared by the package's modules."""

from __future__ import annotations

import os
from typing import Any, Union

import numpy.typing as npt

#: A file-system path: a string or an ``os.PathLike``.
PathLike = Union[str, "os.PathLike[str]"]

#: A numpy array of any dtype and shape.
Array = npt.NDArray[Any]

__all__ = ["Array", "PathLike"]
