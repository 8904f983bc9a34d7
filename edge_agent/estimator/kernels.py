"""Compiled inner loops of the batch paths (numba), one per recursive stage.

A recursive filter such as LMS cannot be vectorised: sample n's weights depend on
sample n-1's error. The batch paths therefore run these loops, compiled by numba,
which perform exactly the operations of the stage's pure-Python :meth:`step` in the
same order (no ``fastmath``: no reassociation, no fused multiply-add), so the batch
output equals the streaming output bit for bit (tests/edge_agent/test_estimator_*).

Compiled eagerly for the types the stages pass (explicit signatures), when this module
is imported, and cached beside this file (``cache=True``): the compile is paid once per
installation and ~0.5 s per process start (importing numba, loading the cached code),
never inside a run. :func:`build_ahead_of_time` compiles the same loops once into an
extension module; where that build is current, importing this module loads it instead
and numba is not imported at all (~15 ms). Only the batch paths import this module
(replay, validation: ``frictionmap[lab]`` installs numba); the truck's 250 Hz ``step()``
path never loads it.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

_NOT_PROBED = ("scipy", "scipy.linalg.cython_blas", "cffi")
"""Optional modules numba probes for as it loads, which these loops never use."""


def _import_numba_without_probes() -> None:
    """Import numba without its start-up probes of scipy and of cffi (~0.4 s of a replay).

    ``numba`` imports scipy to check its version; ``numba.np.arraymath`` imports
    ``scipy.linalg.cython_blas`` only to know whether ``np.dot`` can be compiled, which
    pulls in scipy.linalg and scipy's array-API layer; ``numba.core.typing.cffi_utils``
    imports cffi (and its C parser, pycparser) to type calls of cffi functions. The loops
    here use none of them, so the probes are answered "not installed" while numba loads,
    then forgotten: numba asks scipy again, for real, when something compiles ``np.dot``;
    cffi functions stay untyped in this process (nothing in frictionmap compiles one).
    A module already loaded is left alone; no effect when numba is already loaded.
    """
    if "numba.np.arraymath" in sys.modules:
        return
    blocked = [key for key in _NOT_PROBED if key not in sys.modules]  # loaded: left alone
    for key in blocked:
        sys.modules[key] = None  # type: ignore[assignment]  # import of it: ImportError
    try:
        import numba.core.typing.cffi_utils
        import numba.np.arraymath  # noqa: F401
    finally:
        for key in blocked:
            del sys.modules[key]


KERNELS_ENV = "FRICTIONMAP_KERNELS"
"""Where the loops come from: unset or ``auto``, the ahead-of-time build beside this file
when it is current, else numba; ``jit``, numba always; a directory, the build in it."""
_AOT_DIR = Path(__file__).with_name("__pycache__")


def _aot_name() -> str:
    """The extension module's name: this file's source and numpy's version, hashed, so
    an edit of any loop (or a numpy upgrade) leaves a stale build unused."""
    digest = hashlib.sha256(Path(__file__).read_bytes() + np.__version__.encode())
    return f"_kernels_aot_{digest.hexdigest()[:16]}"


def _load_ahead_of_time() -> ModuleType | None:
    """The loops built by :func:`build_ahead_of_time` from this very source, or None."""
    where = os.environ.get(KERNELS_ENV, "auto")
    if where == "jit":
        return None
    directory = _AOT_DIR if where == "auto" else Path(where)
    name = _aot_name()
    path = directory / (name + importlib.machinery.EXTENSION_SUFFIXES[0])
    spec = importlib.util.spec_from_file_location(name, path) if path.is_file() else None
    if spec is None or spec.loader is None:
        return None
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except ImportError:  # built for another platform: compile instead
        return None
    return module


_AOT = _load_ahead_of_time()
_LOOPS: dict[str, tuple[str, Callable[..., Any]]] = {}
"""Every loop of this module: name -> (numba signature, Python function)."""

_F = "float64[:]"
LMS4_SIGNATURE = (
    f"void({_F}, {_F}, {_F}, boolean[:], {_F}, {_F}, {_F}, {_F}, "
    f"int64, int64, int64, int64, boolean, {_F}, float64, float64, float64, float64)"
)
LATERAL_SIGNATURE = f"void({_F}, {_F}, {_F}, {_F}, boolean, float64, float64, float64, float64)"


def _compiled(signature: str) -> Callable[[Callable[..., Any]], Any]:
    """The loop from the ahead-of-time module when it is built (no numba in the process),
    else ``njit`` with the machine code cached on disk, or for this process only when no
    cache location is writable (a read-only install run by a user without a home)."""

    def wrap(fn: Callable[..., Any]) -> Any:
        _LOOPS[fn.__name__] = (signature, fn)
        if _AOT is not None and hasattr(_AOT, fn.__name__):
            return getattr(_AOT, fn.__name__)
        _import_numba_without_probes()
        from numba import njit

        try:
            return njit(signature, cache=True, nogil=True)(fn)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            return njit(signature, cache=False, nogil=True)(fn)

    return wrap


def build_ahead_of_time(directory: Path = _AOT_DIR) -> Path:
    """Compile every loop, with numba's ``pycc``, into an extension module that later
    imports of this module load instead of numba (~0.5 s less start-up for a replay).

    The same LLVM code as ``njit`` (no ``fastmath``), so the same numbers
    (tests/edge_agent/test_estimator_kernels_aot.py). Needs numba and a C compiler;
    run once after installing, and again after changing a loop (until then the loops
    are compiled by ``njit`` as before)::

        edge-agent build-kernels
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba: pycc is "pending deprecation"
        from numba.pycc import CC

        cc = CC(_aot_name())
        cc.output_dir = str(directory)
        cc.verbose = False
        for name, (signature, fn) in _LOOPS.items():
            cc.export(name, signature)(fn)
        directory.mkdir(parents=True, exist_ok=True)
        cc.compile()
    return directory / cc.output_file


@_compiled(LMS4_SIGNATURE)
def lms4_loop(
    d: np.ndarray,
    ext: np.ndarray,
    x: np.ndarray,
    adapt: np.ndarray,
    ex0: np.ndarray,
    ex1: np.ndarray,
    bias_out: np.ndarray,
    err_out: np.ndarray,
    k0: int,
    span: int,
    sp: int,
    n_extra: int,
    normalized: bool,
    state: np.ndarray,
    rho: float,
    rho_b: float,
    rho_x: float,
    eps: float,
) -> None:
    """:meth:`LmsCanceller.step` for 4 taps over ``d[k0:]`` (eq. 2.6, 2.7, 2.14).

    ``ext`` holds the last ``span - 1`` references (oldest first) then ``u[k0:]``;
    ``state`` is ``[w0, w1, w2, w3, we0, we1, bias, lateral_gain]``, updated in place.
    """
    w0, w1, w2, w3 = state[0], state[1], state[2], state[3]
    we0, we1, bias, lat = state[4], state[5], state[6], state[7]
    for k in range(k0, d.shape[0]):
        j = k - k0 + span - 1
        u0 = ext[j]
        u1 = ext[j - sp]
        u2 = ext[j - 2 * sp]
        u3 = ext[j - 3 * sp]
        xk = x[k]
        y = bias + lat * xk
        y += w0 * u0
        y += w1 * u1
        y += w2 * u2
        y += w3 * u3
        e0 = ex0[k]
        e1 = ex1[k]
        y += we0 * e0
        y += we1 * e1
        e = d[k] - y
        if adapt[k]:
            g = rho * e
            if normalized:
                p = eps
                p += u0 * u0
                p += u1 * u1
                p += u2 * u2
                p += u3 * u3
                p += e0 * e0
                p += e1 * e1
                g = g / p
            w0 += g * u0
            w1 += g * u1
            w2 += g * u2
            w3 += g * u3
            if n_extra:
                we0 += g * e0
                if n_extra == 2:
                    we1 += g * e1
        if rho_x:
            lat += rho_x * xk * e / (eps + xk * xk)
        bias += rho_b * e
        bias_out[k] = bias
        err_out[k] = e
    state[0], state[1], state[2], state[3] = w0, w1, w2, w3
    state[4], state[5], state[6], state[7] = we0, we1, bias, lat


@_compiled(LATERAL_SIGNATURE)
def lateral_gain_loop(
    ds: np.ndarray,
    xs: np.ndarray,
    gains: np.ndarray,
    state: np.ndarray,
    has_base: bool,
    rho: float,
    clip: float,
    eps2: float,
    beta: float,
) -> None:
    """:meth:`LateralCanceller._adapt` over the slow-band arrays ``ds``, ``xs`` (§2.12).

    Writes the gain in force before each sample to ``gains``; ``state`` is
    ``[gain, baseline]`` (the baseline unset when ``has_base`` is false), updated in place.
    """
    k_gain, base = state[0], state[1]
    for i in range(ds.shape[0]):
        gains[i] = k_gain
        xi = xs[i]
        c = ds[i] - k_gain * xi
        if not has_base:
            base = c
            has_base = True
        r = c - base
        if r > clip:
            r = clip
        elif r < -clip:
            r = -clip
        base += beta * (c - base)
        k_gain = k_gain + rho * xi * r / (eps2 + xi * xi)
    state[0], state[1] = k_gain, base


SOS_SIGNATURE = f"void(float64[:, :], {_F}, float64[:, :], {_F})"
IIR1_SIGNATURE = f"void(float64, float64, float64, {_F}, {_F}, {_F})"
FIR_SIGNATURE = f"void({_F}, {_F}, {_F})"
BOXCAR_SIGNATURE = f"void(float64, int64, {_F}, {_F})"


@_compiled(SOS_SIGNATURE)
def sos_loop(sos: np.ndarray, x: np.ndarray, zi: np.ndarray, y: np.ndarray) -> None:
    """``scipy.signal.sosfilt(sos, x, zi=zi)`` into ``y``, ``zi`` updated in place.

    Direct form II transposed per section, the operations of
    :meth:`ButterworthLowpass.step` in its order (so batch equals streaming).
    """
    n_sec = sos.shape[0]
    for k in range(x.shape[0]):
        v = x[k]
        for s in range(n_sec):
            out = sos[s, 0] * v + zi[s, 0]
            zi[s, 0] = sos[s, 1] * v - sos[s, 4] * out + zi[s, 1]
            zi[s, 1] = sos[s, 2] * v - sos[s, 5] * out
            v = out
        y[k] = v


@_compiled(IIR1_SIGNATURE)
def iir1_loop(b0: float, b1: float, a1: float, x: np.ndarray, z: np.ndarray, y: np.ndarray) -> None:
    """``scipy.signal.lfilter([b0, b1], [1, a1], x, zi=z)`` into ``y``; ``z[0]`` updated.

    The first-order recursions of the batch paths (smoothers, leaky integrators, the
    online noise's averaging), direct form II transposed as ``lfilter``.
    """
    zk = z[0]
    for k in range(x.shape[0]):
        xk = x[k]
        yk = b0 * xk + zk
        zk = b1 * xk - a1 * yk
        y[k] = yk
    z[0] = zk


@_compiled(FIR_SIGNATURE)
def fir_loop(w: np.ndarray, ext: np.ndarray, y: np.ndarray) -> None:
    """``y[i] = sum_k w[k] ext[i + n - 1 - k]``: a moving weighted sum of n = len(w)
    samples over ``ext`` (the last n - 1 past samples, oldest first, then the new ones)."""
    n = w.shape[0]
    for i in range(y.shape[0]):
        acc = 0.0
        j = i + n - 1
        for k in range(n):
            acc += w[k] * ext[j - k]
        y[i] = acc


@_compiled(BOXCAR_SIGNATURE)
def boxcar_loop(w: float, n: int, ext: np.ndarray, y: np.ndarray) -> None:
    """:func:`fir_loop` for n equal weights ``w`` in O(1) per sample: a running sum of
    the window, summed afresh every n samples so its rounding cannot accumulate (it
    differs from the direct sum by a few ulps)."""
    acc = 0.0
    for i in range(y.shape[0]):
        j = i + n - 1
        if i % n == 0:
            acc = 0.0
            for k in range(n):
                acc += ext[j - k]
        else:
            acc += ext[j] - ext[j - n]
        y[i] = w * acc


def iir1(b0: float, b1: float, a1: float, x: np.ndarray, z0: float) -> tuple[np.ndarray, float]:
    """:func:`iir1_loop` on an array: the filtered array and the final state."""
    y = np.empty(x.shape[0])
    z = np.array([z0], dtype=float)
    iir1_loop(b0, b1, a1, np.asarray(x, dtype=float), z, y)
    return y, float(z[0])
