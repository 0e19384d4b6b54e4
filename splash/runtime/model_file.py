"""The runtime file: one trained MLP as weights + JSON metadata + a SHA-256 of both, and its numpy forward.

On disk it is an uncompressed, pickle-free ``.npz`` holding
  ``header``  UTF-8 JSON as uint8: format name, version, kind, layer sizes, activations, the
              observation layout (`splash.runtime.layout`) and free metadata (option names, provenance);
  ``W<k>``, ``b<k>``  layer k's weights (in, out) and bias (out,), float32 or float64, little-endian;
  ``sha256``  hex digest (ASCII as uint8) of the header bytes and every array's name, dtype, shape, bytes.
Loading checks, in this order, the container, the format and version, the fields, the digest, the
array shapes, then the kind and the layout the caller asks for, and raises `RuntimeFileError`
saying which check failed. Hidden layers use the stored activation, the last layer is linear.
"""
import hashlib
import json
import os
import platform
import zipfile
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from splash.runtime.layout import LAYOUT_FIELDS, layout_mismatch

FORMAT = "splash-runtime"
RUNTIME_VERSION = 1
KINDS = ("options_policy", "vanilla_policy", "reward")
ACTIVATIONS = ("tanh", "relu")
_HEADER_FIELDS = ("format", "version", "kind", "layers", "activations", "obs_layout", "meta")

PathLike = Union[str, "os.PathLike[str]"]
Layer = Tuple[np.ndarray, np.ndarray]


class RuntimeFileError(ValueError):
    """A runtime file that cannot be used; ``check`` names the failed check (format, version, field,
    sha256, shape, kind, obs_layout), the message names the file and what is wrong."""

    def __init__(self, path: PathLike, check: str, detail: str):
        super().__init__(f"{os.fspath(path)}: {detail}")
        self.path, self.check = os.fspath(path), check


class RuntimeModel:
    """A loaded network: ``forward`` is a numpy MLP pass on normalized observations, in the precision
    the weights were stored in (float32 for networks trained in torch's default: 3x faster than
    float64 at a batch of 1024, and what torch computed)."""

    def __init__(self, kind: str, layers: Sequence[Layer], activations: Sequence[str],
                 obs_layout: Dict[str, object], meta: Dict[str, object], sha256: str):
        self.kind, self.activations = kind, tuple(activations)
        self.obs_layout, self.meta, self.sha256 = obs_layout, meta, sha256
        self.dtype = np.dtype(np.float32 if all(w.dtype == np.float32 for w, _ in layers) else np.float64)
        self._layers = [(np.asarray(w, self.dtype), np.asarray(b, self.dtype)) for w, b in layers]
        low, high = np.asarray(obs_layout["low"], float), np.asarray(obs_layout["high"], float)
        self._mid, self._half = (high + low) / 2.0, (high - low) / 2.0
        self._act = [np.tanh if a == "tanh" else _relu for a in self.activations]

    @property
    def layers(self) -> List[Layer]:
        """The (W (in, out), b (out,)) pairs, input layer first (copies)."""
        return [(w.copy(), b.copy()) for w, b in self._layers]

    @property
    def in_dim(self) -> int:
        return self._layers[0][0].shape[0]

    @property
    def out_dim(self) -> int:
        return self._layers[-1][0].shape[1]

    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """Raw observations -> the [−1, 1] scale of the stored layout (same maths as the simulator's)."""
        return (np.asarray(raw, dtype=float) - self._mid) / self._half

    def forward(self, x: np.ndarray) -> np.ndarray:
        """(N, in_dim) normalized observations -> (N, out_dim) outputs (logits, or reward for (N, 1))."""
        h = np.asarray(x, dtype=self.dtype)
        if h.ndim != 2 or h.shape[1] != self.in_dim:
            raise ValueError(f"forward: input has shape {h.shape}, expected (N, {self.in_dim})")
        for k, (w, b) in enumerate(self._layers):
            h = h @ w
            h += b
            if k < len(self._act):
                self._act[k](h, out=h)
        return h


def _relu(x: np.ndarray, out: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=out)


def platform_versions() -> Dict[str, str]:
    """Python and numpy versions, for a file's provenance (training code adds its own, e.g. torch)."""
    return {"python": platform.python_version(), "numpy": np.__version__}


def save_model(path: PathLike, kind: str, layers: Sequence[Layer], activations: Sequence[str],
               obs_layout: Dict[str, object], meta: Optional[Dict[str, object]] = None) -> str:
    """Write a runtime file; returns its SHA-256. ``layers`` are (W (in, out), b (out,)) pairs, one
    activation per hidden layer; the input size must match ``obs_layout``'s names."""
    arrays = _checked_layers(kind, layers, activations, obs_layout)
    header = {"format": FORMAT, "version": RUNTIME_VERSION, "kind": kind,
              "layers": [list(w.shape) for w, _ in arrays], "activations": list(activations),
              "obs_layout": dict(obs_layout), "meta": dict(meta or {})}
    try:
        text = json.dumps(header, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"save_model: meta or obs_layout is not plain JSON: {exc}") from None
    entries = {"header": np.frombuffer(text.encode("utf-8"), dtype=np.uint8)}
    for k, (w, b) in enumerate(arrays):
        entries[f"W{k}"], entries[f"b{k}"] = w, b
    digest = _digest(entries)
    entries["sha256"] = np.frombuffer(digest.encode("ascii"), dtype=np.uint8)
    tmp = f"{os.fspath(path)}.tmp{os.getpid()}"
    with open(tmp, "wb") as fh:
        np.savez(fh, **entries)
    os.replace(tmp, path)   # never a half-written policy under the real name
    return digest


def _checked_layers(kind: str, layers: Sequence[Layer], activations: Sequence[str],
                    obs_layout: Dict[str, object]) -> List[Layer]:
    if kind not in KINDS:
        raise ValueError(f"save_model: kind {kind!r} is not one of {KINDS}")
    missing = [f for f in LAYOUT_FIELDS if f not in obs_layout]
    if missing:
        raise ValueError(f"save_model: obs_layout lacks {missing}")
    if not layers:
        raise ValueError("save_model: no layers")
    if len(activations) != len(layers) - 1 or any(a not in ACTIVATIONS for a in activations):
        raise ValueError(f"save_model: activations {list(activations)} must be {len(layers) - 1} of {ACTIVATIONS}")
    out, width = [], len(obs_layout["names"])
    for k, (w, b) in enumerate(layers):
        w, b = np.asarray(w), np.asarray(b)
        dtype = np.dtype("<f4") if w.dtype == np.float32 else np.dtype("<f8")
        if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
            raise ValueError(f"save_model: layer {k} has W {w.shape}, b {b.shape}; expected W ({width}, out), b (out,)")
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise ValueError(f"save_model: layer {k} holds non-finite weights")
        out.append((np.ascontiguousarray(w, dtype), np.ascontiguousarray(b, dtype)))
        width = w.shape[1]
    return out


def _digest(entries: Dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name, arr in entries.items():
        h.update(f"{name}:{arr.dtype.str}:{arr.shape};".encode("ascii"))
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def load_model(path: PathLike, kind: Optional[str] = None,
               obs_layout: Optional[Dict[str, object]] = None) -> RuntimeModel:
    """Read and check a runtime file; ``kind`` / ``obs_layout``, when given, must match the file's."""
    entries = _read_entries(path)
    header = _header(path, entries)
    n = len(header["layers"])
    ordered = {"header": entries["header"]}
    for k in range(n):
        for name in (f"W{k}", f"b{k}"):
            if name not in entries:
                raise RuntimeFileError(path, "field", f"array {name!r} is missing (header lists {n} layers)")
            ordered[name] = entries[name]
    stored = bytes(entries["sha256"].astype(np.uint8)).decode("ascii", "replace") if "sha256" in entries else None
    if stored is None:
        raise RuntimeFileError(path, "field", "array 'sha256' is missing")
    actual = _digest(ordered)
    if stored != actual:
        raise RuntimeFileError(path, "sha256", f"SHA-256 mismatch: the file says {stored[:16]}..., its contents "
                                               f"hash to {actual[:16]}... (damaged or edited after it was written)")
    layers = [(ordered[f"W{k}"], ordered[f"b{k}"]) for k in range(n)]
    _check_shapes(path, header, layers)
    if kind is not None and header["kind"] != kind:
        raise RuntimeFileError(path, "kind", f"kind is {header['kind']!r}, expected {kind!r}")
    if obs_layout is not None:
        problem = layout_mismatch(header["obs_layout"], obs_layout)
        if problem:
            raise RuntimeFileError(path, "obs_layout", problem)
    return RuntimeModel(header["kind"], layers, header["activations"], header["obs_layout"], header["meta"], actual)


def _read_entries(path: PathLike) -> Dict[str, np.ndarray]:
    if os.path.isfile(path) and not zipfile.is_zipfile(path):
        raise RuntimeFileError(path, "format", "not a runtime file (not an .npz archive, or cut short)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {name: npz[name] for name in npz.files}
    except FileNotFoundError:
        raise RuntimeFileError(path, "format", "no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise RuntimeFileError(path, "format", f"not a runtime file (cannot read it as .npz: {exc})") from None


def _header(path: PathLike, entries: Dict[str, np.ndarray]) -> Dict[str, object]:
    if "header" not in entries:
        raise RuntimeFileError(path, "format", "not a runtime file (no 'header' entry)")
    try:
        header = json.loads(bytes(entries["header"].astype(np.uint8)).decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise RuntimeFileError(path, "format", f"header is not JSON: {exc}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        got = header.get("format") if isinstance(header, dict) else type(header).__name__
        raise RuntimeFileError(path, "format", f"not a runtime file (format {got!r}, expected {FORMAT!r})")
    if header.get("version") != RUNTIME_VERSION:
        raise RuntimeFileError(path, "version", f"format version {header.get('version')!r}; this runtime reads "
                                                f"version {RUNTIME_VERSION}")
    for field in _HEADER_FIELDS:
        if field not in header:
            raise RuntimeFileError(path, "field", f"header field {field!r} is missing")
    layout = header["obs_layout"]
    for field in LAYOUT_FIELDS:
        if not isinstance(layout, dict) or field not in layout:
            raise RuntimeFileError(path, "field", f"header field 'obs_layout.{field}' is missing")
    if header["kind"] not in KINDS:
        raise RuntimeFileError(path, "kind", f"kind {header['kind']!r} is not one of {KINDS}")
    acts = header["activations"]
    if not isinstance(header["layers"], list) or not header["layers"] or not isinstance(acts, list) \
            or len(acts) != len(header["layers"]) - 1 or any(a not in ACTIVATIONS for a in acts):
        raise RuntimeFileError(path, "field", f"header fields 'layers' / 'activations' are inconsistent: "
                                              f"{header['layers']!r} / {acts!r}")
    return header


def _check_shapes(path: PathLike, header: Dict[str, object], layers: List[Layer]) -> None:
    width = len(header["obs_layout"]["names"])
    for k, ((w, b), size) in enumerate(zip(layers, header["layers"])):
        if w.dtype.kind != "f" or b.dtype.kind != "f":
            raise RuntimeFileError(path, "shape", f"layer {k} is {w.dtype}/{b.dtype}, not floating point")
        if list(w.shape) != list(size) or w.shape[0] != width or b.shape != (w.shape[1],):
            raise RuntimeFileError(path, "shape", f"layer {k} has W {w.shape}, b {b.shape}; header says "
                                                  f"{size}, input width {width}")
        width = w.shape[1]


def files_sha256(paths: Sequence[str]) -> str:
    """One SHA-256 over the bytes of ``paths`` in the given order: the provenance a runtime file
    records of its training data (and what a pipeline step's inputs were)."""
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()
