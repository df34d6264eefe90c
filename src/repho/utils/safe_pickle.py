"""Reading pickle-based input files without running code: one restricted unpickler for all of them.

A pickle is a small program: every global it names is imported and may be called, so reading a
downloaded ``.pkl`` / ``.pth`` / ``.pt`` (or the object arrays of an ``.npz``) with ``pickle``,
``joblib`` or ``torch.load(weights_only=False)`` can run anything. Every loader of repho reads such
files through :class:`SafeUnpickler`, which resolves only the globals below (what VisTracker,
BEHAVE, InterCap, InterTrack, SMPL-H / SMPL-X and PhysHOI / InterAct files really hold: see
docs/inputs.md) and refuses every other one with :func:`repho.errors.refused`:
``<file>: refused: it would import <module>.<name> (a file repho reads may hold data only)``.

- :data:`REAL`: numpy arrays, dtypes and scalars, builtins containers and value types, torch tensor
  and parameter rebuilding; these are the real objects.
- :data:`SUBSTITUTES`: globals whose real function would be too general, replaced by repho's own
  narrow one (latin-1 ``_codecs.encode``, ``copyreg._reconstructor`` of inert classes only, tensor
  storages of plain pickles read again through this module).
- :data:`INERT_NAMES` / :data:`INERT_PREFIXES`: classes of foreign code kept as
  :class:`repho.utils.inert.Inert` data (nothing of theirs is imported).

BUILD (``__setstate__``) is allowed only on numpy arrays and dtypes, ``OrderedDict`` (torch state
dicts) and inert objects. Entry points: :func:`load_pickle` (plain and joblib pickles, compressed as joblib
writes them or not), :func:`load_npz` and :func:`load_torch` (``torch.load`` with this unpickler as
its ``pickle_module``; torch's own reading of tensor storages from the zip holds no code).
"""

from __future__ import annotations

import _compat_pickle
import bz2
import gzip
import importlib
import io
import lzma
import math
import pickle
import zipfile
import zlib
from collections import OrderedDict
from pathlib import Path
from types import SimpleNamespace
from typing import IO, Any, ClassVar

import numpy as np

from repho.errors import RephoError, input_error, refused
from repho.utils.inert import Inert, InertSparse, JoblibArray, inert_class

_CORE = "numpy._core" if int(np.__version__.split(".")[0]) >= 2 else "numpy.core"

REAL: dict[str, str] = {
    "numpy.ndarray": "numpy:ndarray",
    "numpy.dtype": "numpy:dtype",
    **{f"{core}.multiarray._reconstruct": f"{_CORE}.multiarray:_reconstruct" for core in ("numpy.core", "numpy._core")},
    **{f"{core}.multiarray.scalar": f"{_CORE}.multiarray:scalar" for core in ("numpy.core", "numpy._core")},
    **{f"{core}.numeric._frombuffer": f"{_CORE}.numeric:_frombuffer" for core in ("numpy.core", "numpy._core")},
    **{f"builtins.{t}": f"builtins:{t}" for t in (
        "dict", "list", "tuple", "set", "frozenset", "str", "bytes", "bytearray", "int", "float", "complex",
        "bool", "object")},
    "collections.OrderedDict": "collections:OrderedDict",
    "collections.defaultdict": "collections:defaultdict",
    "torch._utils._rebuild_tensor": "torch._utils:_rebuild_tensor",
    "torch._utils._rebuild_tensor_v2": "torch._utils:_rebuild_tensor_v2",
    "torch._utils._rebuild_parameter": "torch._utils:_rebuild_parameter",
}
"""Globals resolved to the real object (name in the file -> ``module:attribute``). NumPy 1 writes
``numpy.core``, NumPy 2 ``numpy._core``; both resolve to the running NumPy's functions. The builtin
types are what OmegaConf metadata (InterTrack's config) names; Python 2 names (``__builtin__``,
``copy_reg``) are mapped first, as pickle does."""

SUBSTITUTES = ("_codecs.encode", "copyreg._reconstructor", "torch.storage._load_from_bytes")
"""Globals answered by repho's narrow replacement (:meth:`SafeUnpickler.substitute`)."""

SPARSE = frozenset(f"scipy.sparse.{m}.{fmt}_{kind}" for fmt in ("csc", "csr") for m in (fmt, f"_{fmt}")
                   for kind in ("matrix", "array"))
"""scipy sparse matrices (the ``J_regressor`` of SMPL-H ``.pkl`` models): :class:`InertSparse`."""

JOBLIB_ARRAY = "joblib.numpy_pickle.NumpyArrayWrapper"
"""joblib's array header; the array bytes after it are read by :meth:`SafeUnpickler.joblib_array`."""

INERT_NAMES = frozenset({"training_utils.TrainState"})
"""Single foreign classes kept as data: InterTrack's train state."""

INERT_PREFIXES = ("chumpy.", "omegaconf.", "configs.structured.", "typing.")
"""Modules whose classes are kept as data: chumpy (MANO v1.2 SMPL-H files), OmegaConf and InterTrack's
``configs.structured`` dataclasses (the ``cfg`` of InterTrack checkpoints) and the ``typing`` names
OmegaConf metadata holds."""

_COMPRESSED = ((b"\x1f\x8b", gzip.decompress), (b"BZ", bz2.decompress), (b"\xfd7zXZ", lzma.decompress),
               (b"\x5d\x00", lzma.decompress), (b"\x78", zlib.decompress))
"""joblib's compressors by magic bytes (gzip, bz2, xz, lzma, zlib)."""

_BUILDABLE = (Inert, np.ndarray, np.dtype, OrderedDict)
"""Types BUILD may give state to (``__setstate__`` / ``__dict__`` update)."""


class SafeUnpickler(pickle._Unpickler):
    """pickle's pure-Python unpickler restricted to the module's allow-list.

    The pure-Python one because joblib writes array bytes between pickle opcodes: after the BUILD of
    a joblib array header they are read straight from the file, as joblib reads them. Use
    :func:`bound` to get the class for one file (its name goes into the refusal).
    """

    source: ClassVar[str] = "input"
    """The file named in refusals."""

    dispatch = dict(pickle._Unpickler.dispatch)

    def __init__(self, file: IO[bytes], **kwargs: Any) -> None:
        kwargs.setdefault("encoding", "latin1")  # Python 2 pickles of numpy arrays (SMPL-H models)
        super().__init__(file, **kwargs)
        self._raw = file

    def find_class(self, module: str, name: str) -> Any:
        module, name = _compat_pickle.NAME_MAPPING.get((module, name), (module, name))
        module = _compat_pickle.IMPORT_MAPPING.get(module, module)
        full = f"{module}.{name}"
        if full in REAL:
            where, attr = REAL[full].split(":")
            return getattr(importlib.import_module(where), attr)
        if full in SUBSTITUTES:
            return self.substitute(full)
        if full in SPARSE:
            return inert_class(full, InertSparse)
        if full == JOBLIB_ARRAY:
            return JoblibArray
        if full in INERT_NAMES or full.startswith(INERT_PREFIXES):
            return inert_class(full)
        raise refused(self.source, full)

    def substitute(self, full: str) -> Any:
        """repho's replacement for one of :data:`SUBSTITUTES`."""
        if full == "_codecs.encode":
            return _latin1_encode
        if full == "copyreg._reconstructor":
            return _reconstructor
        source = self.source
        return lambda data: load_torch(io.BytesIO(data), source=source)

    def load_build(self) -> None:
        inst = self.stack[-2]
        if not isinstance(inst, _BUILDABLE):
            raise pickle.UnpicklingError(f"state for a {type(inst).__name__} object (only data objects take state)")
        super().load_build()
        if isinstance(self.stack[-1], JoblibArray):
            self.stack[-1] = self.joblib_array(self.stack[-1])

    dispatch[pickle.BUILD[0]] = load_build

    def joblib_array(self, header: JoblibArray) -> np.ndarray:
        """Read the array that follows ``header`` in the file (as joblib's ``read_array`` does)."""
        dtype, shape, order, padded = header.layout()
        if dtype.hasobject:  # a nested pickle stream, read with the same allow-list
            array = type(self)(self._raw, encoding=self.encoding).load()
            if not isinstance(array, np.ndarray):
                raise pickle.UnpicklingError(f"joblib object array holds a {type(array).__name__}")
            return array
        if padded:
            self._read_exactly(int.from_bytes(self._read_exactly(1), "little"))
        count = math.prod(shape)
        flat = np.frombuffer(self._read_exactly(count * dtype.itemsize), dtype=dtype, count=count)
        array = flat.reshape(shape[::-1]).T if order == "F" else flat.reshape(shape)
        return array.astype(dtype.newbyteorder("="))

    def _read_exactly(self, n: int) -> bytes:
        data = self._raw.read(n)
        if len(data) != n:
            raise EOFError(f"array data truncated ({len(data)} of {n} bytes)")
        return data


def bound(source: str | Path) -> type[SafeUnpickler]:
    """:class:`SafeUnpickler` naming ``source`` in its refusals."""
    return type("SafeUnpickler", (SafeUnpickler,), {"source": str(source)})


def load_pickle(path: Path, what: str = "pickle") -> Any:
    """A plain or joblib pickle (uncompressed, or compressed as joblib writes it); RephoError
    ``<file>: not a readable <what> (...)`` when it is broken, the refusal when it names a global
    outside the allow-list."""
    try:
        with open(path, "rb") as fh:
            return bound(path)(_decompressed(fh)).load()
    except RephoError:
        raise
    except Exception as exc:  # truncated or foreign pickles raise many types
        raise input_error(path, None, f"not a readable {what} ({type(exc).__name__}: {exc})") from None


def load_npz(path: Path, what: str = ".npz") -> dict[str, Any]:
    """Every ``.npy`` member of an ``.npz`` by name; object arrays go through :class:`SafeUnpickler`
    (``np.load(allow_pickle=True)`` would unpickle them with no restriction)."""
    try:
        with zipfile.ZipFile(path) as zf:
            out = {}
            for member in zf.namelist():
                if member.endswith(".npy"):
                    with zf.open(member) as fh:
                        out[member[:-4]] = _read_npy(path, fh)
            return out
    except RephoError:
        raise
    except Exception as exc:  # bad zip, bad header, truncated member
        raise input_error(path, None, f"not a readable {what} ({type(exc).__name__}: {exc})") from None


def load_torch(file: Path | IO[bytes], what: str = "torch file", source: str | Path | None = None) -> Any:
    """``torch.load`` (CPU) of a file written by ``torch.save`` whose pickle goes through
    :class:`SafeUnpickler`; errors as :func:`load_pickle`. ``source`` names the file in messages
    (default ``file``)."""
    import torch

    source = file if source is None else source
    cls = bound(source)
    module = SimpleNamespace(__name__=__name__, Unpickler=cls, load=lambda f, **kw: cls(f, **kw).load())
    try:
        # weights_only=False only lets torch take this pickle_module: SafeUnpickler is the restriction
        return torch.load(file, map_location="cpu", weights_only=False, pickle_module=module)
    except RephoError:
        raise
    except Exception as exc:  # truncated zip, broken pickle, ...
        raise input_error(source, None, f"not a readable {what} ({type(exc).__name__}: {exc})") from None


def _decompressed(fh: IO[bytes]) -> IO[bytes]:
    head = fh.read(5)
    fh.seek(0)
    for magic, decompress in _COMPRESSED:
        if head.startswith(magic):
            return io.BytesIO(decompress(fh.read()))
    if head.startswith(b"ZF"):
        raise pickle.UnpicklingError("compressed by joblib < 0.10, which repho does not read; re-save it")
    return fh


def _read_npy(path: Path, fh: IO[bytes]) -> np.ndarray:
    fmt = np.lib.format
    version = fmt.read_magic(fh)
    header = {(1, 0): fmt.read_array_header_1_0, (2, 0): fmt.read_array_header_2_0}.get(version)
    if header is None:
        raise ValueError(f"npy format version {version} is not read")
    shape, fortran, dtype = header(fh)
    if dtype.hasobject:
        array = bound(path)(fh).load()
        if not isinstance(array, np.ndarray):
            raise ValueError(f"object member holds a {type(array).__name__}")
        return array
    count = math.prod(shape)
    data = fh.read(count * dtype.itemsize)
    if len(data) != count * dtype.itemsize:
        raise EOFError("npy member truncated")
    return np.frombuffer(data, dtype=dtype, count=count).reshape(shape, order="F" if fortran else "C").copy()


def _latin1_encode(text: str, encoding: str = "latin1") -> bytes:
    """``_codecs.encode`` as Python 2 era pickles use it (bytes written as latin-1 text)."""
    if encoding not in ("latin1", "latin-1"):
        raise pickle.UnpicklingError(f"_codecs.encode with encoding {encoding!r}")
    return text.encode("latin1")


def _reconstructor(cls: type, base: type, state: Any) -> Inert:
    """``copyreg._reconstructor`` (protocol 0/1 objects) for inert classes only."""
    if not (isinstance(cls, type) and issubclass(cls, Inert) and base is object and state is None):
        raise pickle.UnpicklingError(f"copyreg._reconstructor of {getattr(cls, '__name__', cls)!r}")
    return cls()
