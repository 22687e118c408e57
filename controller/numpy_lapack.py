"""numpy's own LAPACK routines (dgeev, dgesv, zgesv) and glibc's clog, callable from numba-compiled code,
and numpy.linalg.eig / inv of a small matrix through them (eig, inverse_real, inverse_complex).

Why numpy's and not the LAPACK numba binds (scipy's, controller.ident_kernel): the frozen-time modes rows
were computed by ``numpy.linalg.eig`` / ``inv`` and ``numpy.log``; the compiled row
(controller.modes_kernel) must give the same bits, and scipy's wheel ships another OpenBLAS build
(0.3.30 against numpy's 0.3.31 here), whose Householder and rotation kernels need not round alike.
So the routines are looked up, by their symbol names, in the OpenBLAS that ``numpy.linalg`` itself is
linked to (dlsym on numpy's ``_umath_linalg`` extension searches its dependencies), and registered with
LLVM under fixed names of ours (llvmlite ``add_symbol``: ``vvroll_numpy_dgeev`` ...), which numba's cached
kernels keep, so a cache written under one numpy build links to the routines of the one loaded.
numpy's complex ``log`` is the C library's ``clog`` (glibc's here: bit-equal on 600,000 values,
/work/notes/record9/exp_ops2.py), declared to LLVM as ``{double, double} clog(double, double)`` (the
x86-64 System V form of ``double complex clog(double complex)``).

AVAILABLE is False when numpy's LAPACK is not found under a known ILP64 name (another numpy build), or
off x86-64 Linux: the callers then use their numpy references (the same numbers, slower).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform
import sys

import llvmlite.binding as ll
import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

# (LAPACK name pattern, CBLAS name pattern) of ILP64 builds (64-bit integers): numpy's own wheels
# (scipy-openblas64), then plain ILP64 OpenBLAS. An LP64 build is not used (AVAILABLE False).
_PATTERNS = (("scipy_{}_64_", "scipy_cblas_{}64_"), ("{}_64_", "cblas_{}64_"))
_ROUTINES = ("dgeev", "dgesv", "zgesv")
_CBLAS = ("dgemm", "zgemm")
INT = np.int64  # LAPACK's and CBLAS's integers in those builds
# The names the kernels call: fixed, whatever numpy's build names them, so numba's cached kernels (which keep
# the name, not the address) link to the routines of the numpy loaded now, with the same integer width.
_ALIASES = {r: f"vvroll_numpy_{r}" for r in _ROUTINES + _CBLAS}


def _find():
    try:
        from numpy.linalg import _umath_linalg
        lib = ctypes.CDLL(_umath_linalg.__file__)
    except (ImportError, OSError):
        return None
    for lapack, cblas in _PATTERNS:
        names = {r: lapack.format(r) for r in _ROUTINES} | {r: cblas.format(r) for r in _CBLAS}
        try:
            return {r: (n, ctypes.cast(getattr(lib, n), ctypes.c_void_p).value) for r, n in names.items()}
        except AttributeError:
            continue
    return None


_ADDRESSES = _find()
AVAILABLE = _ADDRESSES is not None and platform.machine() in ("x86_64", "AMD64") and sys.platform.startswith("linux")
if AVAILABLE:  # else never called (the callers check AVAILABLE)
    for _routine, (_name, _address) in _ADDRESSES.items():
        ll.add_symbol(_ALIASES[_routine], _address)
        ll.add_symbol(_name, _address)  # kernels cached before the aliases (c0d3fd7-c1c612d) name the build's symbol
    libm = ctypes.util.find_library("m")
    if libm:
        ll.load_library_permanently(libm)
_names = _ALIASES

_P = types.voidptr
_L = types.int64  # the hidden lengths of the Fortran character arguments (gfortran: size_t)
#: dgeev(jobvl, jobvr, n, a, lda, wr, wi, vl, ldvl, vr, ldvr, work, lwork, info, len(jobvl), len(jobvr))
dgeev = types.ExternalFunction(_names["dgeev"], types.void(*([_P] * 14), _L, _L))
#: dgesv(n, nrhs, a, lda, ipiv, b, ldb, info), and zgesv alike (complex a, b)
dgesv = types.ExternalFunction(_names["dgesv"], types.void(*([_P] * 8)))
zgesv = types.ExternalFunction(_names["zgesv"], types.void(*([_P] * 8)))
_I32, _N = types.int32, types.int64
#: cblas_dgemm(order, transa, transb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc) (alpha, beta: doubles)
cblas_dgemm = types.ExternalFunction(_names["dgemm"], types.void(_I32, _I32, _I32, _N, _N, _N, types.float64, _P, _N, _P,
                                                                 _N, types.float64, _P, _N))
#: cblas_zgemm alike, alpha and beta by pointer
cblas_zgemm = types.ExternalFunction(_names["zgemm"], types.void(_I32, _I32, _I32, _N, _N, _N, _P, _P, _N, _P, _N, _P, _P,
                                                                 _N))
ROW_MAJOR, NO_TRANS = 101, 111


@intrinsic
def clog(typingctx, re, im):
    """(Re, Im) of the C library's clog(re + i im), inside numba-compiled code (as numpy.log of a complex)."""
    sig = types.UniTuple(types.float64, 2)(types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f64 = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.LiteralStructType([f64, f64]),
                                                                            [f64, f64]), "clog")
        res = builder.call(fn, args)
        return context.make_tuple(builder, signature.return_type,
                                  [builder.extract_value(res, 0), builder.extract_value(res, 1)])
    return sig, codegen


@njit(cache=True)
def eig(m):
    """numpy.linalg.eig of a real square matrix by numpy's dgeev: (info, all real, wr, wi, V real (n, n)
    right eigenvectors as dgeev packs them: a complex pair's real and imaginary parts in two columns)."""
    n = m.shape[0]
    a = np.asfortranarray(m.copy())
    wr = np.empty(n)
    wi = np.empty(n)
    vl = np.empty(1)
    vr = np.empty((n, n), dtype=np.float64).T  # Fortran order
    jobs = np.array([ord("N"), ord("V")], dtype=np.uint8)
    ints = np.array([n, n, 1, n, -1, 0], dtype=INT)  # n, lda, ldvl, ldvr, lwork, info
    query = np.empty(1)
    dgeev(jobs[0:].ctypes, jobs[1:].ctypes, ints[0:].ctypes, a.ctypes, ints[1:].ctypes, wr.ctypes, wi.ctypes,
          vl.ctypes, ints[2:].ctypes, vr.ctypes, ints[3:].ctypes, query.ctypes, ints[4:].ctypes, ints[5:].ctypes, 1, 1)
    lwork = int(query[0])
    work = np.empty(max(lwork, 1))
    ints[4] = lwork
    dgeev(jobs[0:].ctypes, jobs[1:].ctypes, ints[0:].ctypes, a.ctypes, ints[1:].ctypes, wr.ctypes, wi.ctypes,
          vl.ctypes, ints[2:].ctypes, vr.ctypes, ints[3:].ctypes, work.ctypes, ints[4:].ctypes, ints[5:].ctypes, 1, 1)
    info = int(ints[5])
    real = True
    for i in range(n):
        if wi[i] != 0.0:
            real = False
    a[0, 0] = vl[0] + work[0] + query[0] + jobs[0]  # keep the buffers alive past the calls (.ctypes does not)
    return info, real, wr, wi, np.ascontiguousarray(vr)


@njit(cache=True)
def solve_real(v, rhs):
    """numpy.linalg.solve(v, rhs) of real arrays by numpy's dgesv: (info, solution (n, m))."""
    n, m = v.shape[0], rhs.shape[1]
    a = np.asfortranarray(v.copy())
    x = np.asfortranarray(rhs.copy())
    ipiv = np.empty(n, dtype=INT)
    ints = np.array([n, m, n, n, 0], dtype=INT)  # n, nrhs, lda, ldb, info
    dgesv(ints[0:].ctypes, ints[1:].ctypes, a.ctypes, ints[2:].ctypes, ipiv.ctypes, x.ctypes, ints[3:].ctypes,
          ints[4:].ctypes)
    a[0, 0] = ipiv[0]
    return int(ints[4]), np.ascontiguousarray(x)


@njit(cache=True)
def solve_complex(v, rhs):
    """numpy.linalg.solve(v, rhs) of complex arrays by numpy's zgesv: (info, solution (n, m))."""
    n, m = v.shape[0], rhs.shape[1]
    a = np.asfortranarray(v.copy())
    x = np.asfortranarray(rhs.copy())
    ipiv = np.empty(n, dtype=INT)
    ints = np.array([n, m, n, n, 0], dtype=INT)
    zgesv(ints[0:].ctypes, ints[1:].ctypes, a.ctypes, ints[2:].ctypes, ipiv.ctypes, x.ctypes, ints[3:].ctypes,
          ints[4:].ctypes)
    a[0, 0] = ipiv[0]
    return int(ints[4]), np.ascontiguousarray(x)


@njit(cache=True)
def inverse_real(v):
    """numpy.linalg.inv by numpy's dgesv (A X = I): (info, inverse)."""
    return solve_real(v, np.eye(v.shape[0]))


@njit(cache=True)
def inverse_complex(v):
    """numpy.linalg.inv of a complex matrix by numpy's zgesv: (info, inverse)."""
    return solve_complex(v, np.eye(v.shape[0]).astype(np.complex128))


@njit(cache=True)
def matmul_real(a, b):
    """a @ b of C-contiguous real matrices as numpy's matmul computes it (cblas_dgemm, row major)."""
    m, k, n = a.shape[0], a.shape[1], b.shape[1]
    out = np.empty((m, n))
    cblas_dgemm(ROW_MAJOR, NO_TRANS, NO_TRANS, m, n, k, 1.0, a.ctypes, k, b.ctypes, n, 0.0, out.ctypes, n)
    return out


@njit(cache=True)
def matmul_complex(a, b):
    """a @ b of C-contiguous complex matrices as numpy's matmul computes it (cblas_zgemm, row major)."""
    m, k, n = a.shape[0], a.shape[1], b.shape[1]
    out = np.empty((m, n), dtype=np.complex128)
    scalars = np.array([1.0 + 0j, 0j])
    cblas_zgemm(ROW_MAJOR, NO_TRANS, NO_TRANS, m, n, k, scalars[0:].ctypes, a.ctypes, k, b.ctypes, n, scalars[1:].ctypes,
                out.ctypes, n)
    scalars[0] = a[0, 0] + b[0, 0]  # keep the buffers alive past the call
    return out
