"""Objects of foreign classes found in input files, kept as data (see :mod:`repho.utils.safe_pickle`).

A pickle that holds an object of some library's class names that class; unpickling normally imports
it and runs its constructor or ``__setstate__``. For the few foreign classes real input files hold
(InterTrack's config and train state, chumpy objects of MANO-era model files, scipy sparse matrices,
joblib's array headers) repho gives the unpickler an :class:`Inert` subclass of the same name
instead: it records the call arguments and the state, imports nothing and runs nothing.
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np


class Inert:
    """An object of the foreign class :attr:`name` as plain data.

    ``args`` / ``kwargs``: the arguments the pickle called the class (or its ``__new__``) with;
    ``state``: what BUILD gave (``__setstate__``); ``items`` / ``elements``: what SETITEMS /
    APPENDS added.
    """

    name: ClassVar[str] = "?"
    """``module.qualname`` of the class the file named."""

    def __new__(cls, *args: Any, **kwargs: Any) -> Inert:
        self = super().__new__(cls)
        self.args, self.kwargs, self.state = args, kwargs, None
        self.items: dict[Any, Any] = {}
        self.elements: list[Any] = []
        return self

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __setitem__(self, key: Any, value: Any) -> None:
        self.items[key] = value

    def append(self, value: Any) -> None:
        self.elements.append(value)

    def extend(self, values: Any) -> None:
        self.elements.extend(values)

    def __repr__(self) -> str:
        return f"<{self.name} (inert)>"


class InertSparse(Inert):
    """A scipy CSC / CSR matrix (SMPL-H's ``J_regressor``): its ``data``, ``indices``, ``indptr``
    and shape, checked and turned dense by :meth:`toarray` without scipy."""

    def toarray(self) -> np.ndarray:
        """(rows, cols) dense matrix; ValueError when the stored arrays are inconsistent."""
        st = self.state if isinstance(self.state, dict) else {}
        try:
            shape = tuple(int(n) for n in st.get("_shape", st.get("shape")))
            data, indices, indptr = (np.asarray(st[k]) for k in ("data", "indices", "indptr"))
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{self.name}: not a complete sparse matrix") from None
        if len(shape) != 2 or min(shape) < 0 or data.dtype.kind not in "biuf" or indices.dtype.kind not in "iu":
            raise ValueError(f"{self.name}: shape {shape}, data {data.dtype}, indices {indices.dtype}")
        csc = "csc" in self.name
        major, minor = (shape[1], shape[0]) if csc else shape
        n = indices.size
        counts = np.diff(indptr.astype(np.int64))
        if (indptr.shape != (major + 1,) or data.shape != (n,) or indices.shape != (n,) or indptr[0] != 0
                or indptr[-1] != n or np.any(counts < 0) or (n and (indices.min() < 0 or indices.max() >= minor))):
            raise ValueError(f"{self.name}: inconsistent data / indices / indptr for shape {shape}")
        dense = np.zeros(shape, dtype=data.dtype)
        lines = np.repeat(np.arange(major), counts)
        np.add.at(dense, (indices, lines) if csc else (lines, indices), data)
        return dense


class JoblibArray(Inert):
    """joblib's ``NumpyArrayWrapper``: the header of an array whose bytes follow it in the file."""

    def layout(self) -> tuple[np.dtype, tuple[int, ...], str, bool]:
        """dtype, shape, order (``C`` / ``F``) and whether an alignment padding precedes the bytes;
        ValueError unless the header describes a plain numpy array."""
        st = self.state if isinstance(self.state, dict) else {}
        dtype, shape, order = st.get("dtype"), st.get("shape"), st.get("order", "C")
        if st.get("subclass") is not np.ndarray or not isinstance(dtype, np.dtype) or order not in ("C", "F"):
            raise ValueError("joblib array header does not describe a plain numpy array")
        if not isinstance(shape, tuple) or not all(isinstance(n, int) and n >= 0 for n in shape):
            raise ValueError(f"joblib array header: bad shape {shape!r}")
        return dtype, shape, order, st.get("numpy_array_alignment_bytes") is not None


@functools.cache
def inert_class(name: str, base: type[Inert] = Inert) -> type[Inert]:
    """The :class:`Inert` subclass standing for the foreign class ``name`` (one per name)."""
    return type(name.rsplit(".", 1)[-1], (base,), {"name": name, "__module__": __name__})
