"""A torch state-dict file read without torch and without executing it: its tensors as NumPy
arrays, so that a policy's weights are checked (dtype, finite values, sizes) before torch is
imported or a network is built.

A ``torch.save`` file is a zip of ``<name>/data.pkl`` (a pickle of the dict, each tensor a call
of ``torch._utils._rebuild_tensor_v2`` on a storage that names a ``data/<key>`` member) and those
members. The pickle is read by an unpickler whose ``find_class`` answers only with the stand-ins
below (an OrderedDict, the tensor rebuild, the storage dtypes); any other global refuses the file.
So nothing is imported or called that the file names. `amot_mj.io.load_weights` then loads the
same file with ``torch.load(weights_only=True)``, the authority on its contents.
"""

from __future__ import annotations

import collections
import io
import pickle
import zipfile
from pathlib import Path

import numpy as np

from amot_mj.errors import FileFormatError

__all__ = ["MAX_WEIGHTS_BYTES", "read_state_arrays"]

MAX_WEIGHTS_BYTES = 2 ** 28  # a weights file's members, decompressed (shipped: under 1 MB)
_STORAGES = {"FloatStorage": np.float32, "DoubleStorage": np.float64,
             "HalfStorage": np.float16, "BFloat16Storage": np.uint16, "LongStorage": np.int64,
             "IntStorage": np.int32, "ShortStorage": np.int16, "CharStorage": np.int8,
             "ByteStorage": np.uint8, "BoolStorage": np.bool_}


class _Storage:
    def __init__(self, name: str):
        self.name, self.dtype = name, _STORAGES[name]


def _rebuild(storage, offset, size, stride, *_rest):
    """A tensor as an array: ``storage`` (its flat data, an array) viewed at ``offset`` with
    ``size`` (strides must describe a dense, row-major tensor, as a state dict's are)."""
    size = tuple(size)
    count = int(np.prod(size, dtype=np.int64))
    if not isinstance(storage, np.ndarray) or offset < 0 or offset + count > storage.size:
        raise ValueError(f"a tensor of shape {size} at offset {offset} exceeds its storage")
    out = storage[offset:offset + count].reshape(size)
    out.flags.writeable = False
    return out


def _parameter(tensor, *_rest):
    return tensor


class _Reader(pickle.Unpickler):
    def __init__(self, data: bytes, zf: zipfile.ZipFile, prefix: str):
        super().__init__(io.BytesIO(data))
        self.zf, self.prefix = zf, prefix

    def find_class(self, module, name):
        allowed = {("collections", "OrderedDict"): collections.OrderedDict,
                   ("torch._utils", "_rebuild_tensor_v2"): _rebuild,
                   ("torch._utils", "_rebuild_parameter"): _parameter}
        if (module, name) in allowed:
            return allowed[(module, name)]
        if module == "torch" and name in _STORAGES:
            return _Storage(name)
        raise pickle.UnpicklingError(f"it names {module}.{name}, which a state dict of amot_mj "
                                     "does not hold")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"
                and isinstance(pid[1], _Storage) and isinstance(pid[2], str)):
            raise pickle.UnpicklingError(f"an unknown storage record {pid!r:.80}")
        _, storage, key, _location, numel = pid
        raw = self.zf.read(f"{self.prefix}data/{key}")
        dtype = np.dtype(storage.dtype).newbyteorder("<")
        if not isinstance(numel, int) or numel * dtype.itemsize > len(raw):
            raise pickle.UnpicklingError(f"storage {key} holds {len(raw)} bytes, fewer than "
                                         f"{numel!r:.20} elements of {dtype}")
        arr = np.frombuffer(raw, dtype, count=numel)
        if storage.name == "BFloat16Storage":
            arr = arr.view(np.uint16)
        return _Typed(arr, storage.name)


class _Typed(np.ndarray):
    """A storage's data, with the storage's torch type name (``torch_type``)."""

    def __new__(cls, arr, torch_type: str):
        obj = np.asarray(arr).view(cls)
        obj.torch_type = torch_type
        return obj

    def __array_finalize__(self, obj):
        self.torch_type = getattr(obj, "torch_type", None)


def read_state_arrays(path: str | Path, what: str = "weights",
                      fix: str = "retrain or restore it") -> dict:
    """The top-level dict of the torch file ``path``, each tensor an array carrying the torch
    type of its storage (``arr.torch_type``, e.g. ``"FloatStorage"``); FileFormatError naming the
    file when it is not a zip of a state dict, claims more than `MAX_WEIGHTS_BYTES`, or names
    anything but tensors, dicts and plain values."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            if sum(i.file_size for i in infos) > MAX_WEIGHTS_BYTES:
                raise FileFormatError(f"{what} {path} claims more than {MAX_WEIGHTS_BYTES} bytes "
                                      f"decompressed; {fix}")
            if any(i.flag_bits & 0x1 for i in infos):
                raise FileFormatError(f"{what} {path} has an encrypted member; {fix}")
            pkl = [i.filename for i in infos if i.filename.endswith("data.pkl")]
            if len(pkl) != 1:
                raise FileFormatError(f"{what} {path} is not a torch file (no single data.pkl); "
                                      f"{fix}")
            prefix = pkl[0][:-len("data.pkl")]
            obj = _Reader(zf.read(pkl[0]), zf, prefix).load()
    except FileFormatError:
        raise
    except (zipfile.BadZipFile, pickle.UnpicklingError, KeyError, ValueError, TypeError,
            EOFError, OSError, IndexError, AttributeError, RecursionError, MemoryError,
            NotImplementedError, OverflowError) as err:
        raise FileFormatError(f"{what} {path} is corrupt or not a torch file of amot_mj "
                              f"({type(err).__name__}: {' '.join(str(err).split())[:200]}); "
                              f"{fix}") from None
    except Exception as err:  # noqa: BLE001 - zlib and struct raise their own types
        raise FileFormatError(f"{what} {path} is corrupt ({type(err).__name__}); {fix}") \
            from None
    if not isinstance(obj, dict):
        raise FileFormatError(f"{what} {path} holds a {type(obj).__name__}, not a dict; {fix}")
    return obj
