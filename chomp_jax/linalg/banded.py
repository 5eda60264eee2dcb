"""Banded symmetric positive definite linear algebra in JAX.

Storage is the LAPACK / SciPy *lower banded* form: a symmetric matrix ``A`` of size n with
half bandwidth ``bw`` is stored as ``ab`` of shape ``(bw + 1, n)`` with
``ab[i, j] = A[j + i, j]`` (row 0 is the diagonal, row i the i-th sub-diagonal). This is
the layout of ``scipy.linalg.cholesky_banded(ab, lower=True)``. Entries of the last ``i``
columns of row ``i`` lie past the end of the matrix and are ignored (read as zero); every
function here writes zeros there.

The Cholesky factor ``L`` (``A = L Lᵀ``) is stored in the same form. All functions are
pure, take ``bw`` statically from ``ab.shape[0] - 1``, never form a dense matrix (except the
debugging helpers ``dense_from_banded`` / ``banded_from_dense``), and work under ``jax.jit``
and ``jax.vmap`` in float32 and float64. Batches of matrices or right-hand sides are
handled with ``jax.vmap``; several right-hand sides of one matrix are best passed as the
columns of a ``(n, k)`` array (one scan instead of k).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
from jax import lax

from chomp_jax.linalg.random import standard_normal

__all__ = [
    "banded_from_dense",
    "banded_matvec",
    "cho_solve_banded",
    "cholesky_banded",
    "dense_from_banded",
    "logdet_banded",
    "sample_banded",
    "solve_lower_banded",
    "solve_upper_banded",
]


def _inexact(x: jax.Array) -> jax.Array:
    """``x`` as a JAX array of a floating dtype (integers become the default float)."""
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.inexact):
        x = x.astype(jnp.result_type(float))
    return x


def _check_banded(ab: jax.Array, name: str = "ab") -> tuple[int, int]:
    """Validate a banded array and return ``(bw, n)``."""
    if ab.ndim != 2 or ab.shape[0] < 1:
        raise ValueError(
            f"{name} must have shape (bw + 1, n) (lower banded storage); got {ab.shape}. "
            "Use jax.vmap for batches of matrices."
        )
    return ab.shape[0] - 1, ab.shape[1]


def _valid_mask(bw: int, n: int) -> jax.Array:
    """(bw + 1, n) bool: True where ``ab[i, j]`` lies inside the matrix (``j + i < n``)."""
    i = jnp.arange(bw + 1)[:, None]
    j = jnp.arange(n)[None, :]
    return j + i < n


def _zero_past_end(ab: jax.Array) -> jax.Array:
    """Zero the entries of ``ab`` that lie past the end of the matrix."""
    bw, n = ab.shape[0] - 1, ab.shape[1]
    return jnp.where(_valid_mask(bw, n), ab, jnp.zeros((), ab.dtype))


def _rows_from_bands(ab: jax.Array) -> jax.Array:
    """Convert column-banded storage to row-banded storage.

    Args:
      ab: (bw + 1, n) lower banded storage, ``ab[i, j] = M[j + i, j]``.

    Returns:
      (n, bw + 1) array ``r`` with ``r[j, bw - i] = M[j, j - i]`` (zero for ``j - i < 0``),
      i.e. row j holds the band part of matrix row j, oldest column first, diagonal last.

    """
    bw, n = ab.shape[0] - 1, ab.shape[1]
    cols = []
    for d in range(bw + 1):
        i = bw - d  # offset below the diagonal
        k = min(i, n)
        # M[j, j - i] = ab[i, j - i]: shift row i of the bands down by i rows.
        cols.append(jnp.concatenate([jnp.zeros((k,), ab.dtype), ab[i, : n - k]]))
    return jnp.stack(cols, axis=1)


def _bands_from_rows(r: jax.Array) -> jax.Array:
    """Inverse of ``_rows_from_bands``: (n, bw + 1) row storage -> (bw + 1, n) bands."""
    n, bw = r.shape[0], r.shape[1] - 1
    rows = []
    for i in range(bw + 1):
        k = min(i, n)
        # ab[i, j] = M[j + i, j] = r[j + i, bw - i]; zero past the end.
        rows.append(jnp.concatenate([r[k:, bw - i], jnp.zeros((k,), r.dtype)]))
    return jnp.stack(rows, axis=0)


def cholesky_banded(ab: jax.Array) -> jax.Array:
    """Cholesky factor of a banded symmetric positive definite matrix.

    A ``lax.scan`` over the rows carries only the last ``bw`` rows of the factor, so the
    cost is O(n·bw²) time and O(n·bw) memory. Like ``numpy.linalg.cholesky`` under jit, a
    matrix that is not positive definite gives NaN entries instead of an exception.

    Args:
      ab: (bw + 1, n) lower banded storage of the SPD matrix A, ``ab[i, j] = A[j + i, j]``.

    Returns:
      (bw + 1, n) lower banded storage of the lower triangular factor L with A = L Lᵀ
      (the same array as ``scipy.linalg.cholesky_banded(ab, lower=True)``), zeros past the
      end.

    """
    ab = _inexact(ab)
    bw, n = _check_banded(ab)
    if n == 0:
        return ab
    a_rows = _rows_from_bands(ab)  # (n, bw + 1), a_rows[j, d] = A[j, j - bw + d]
    dtype = ab.dtype

    def step(window: jax.Array, a: jax.Array) -> tuple[jax.Array, jax.Array]:
        # window[p] is the row-stored factor row k = j - bw + p; rows before the start are
        # identity rows (unit diagonal), which makes the leading rows need no special case:
        # their A entries are zero, so the computed L entries are exactly zero.
        r = []
        for d in range(bw):
            # L[j, k] = (A[j, k] - sum_{m < k} L[j, m] L[k, m]) / L[k, k], k = j - bw + d.
            # L[k, j - bw + e] sits at window[d, e - d + bw] for e < d.
            acc = a[d]
            if d > 0:
                acc = acc - jnp.dot(jnp.stack(r), window[d, bw - d : bw])
            r.append(acc / window[d, bw])
        diag_sq = a[bw]
        if bw > 0:
            rv = jnp.stack(r)
            diag_sq = diag_sq - jnp.dot(rv, rv)
        r.append(jnp.sqrt(diag_sq))
        row = jnp.stack(r)
        # Append then drop the oldest (also right for bw = 0, an empty window).
        window = jnp.concatenate([window, row[None]], axis=0)[1:]
        return window, row

    init = jnp.zeros((bw, bw + 1), dtype).at[:, bw].set(1.0)
    _, l_rows = lax.scan(step, init, a_rows)
    return _bands_from_rows(l_rows)


def _as_matrix_rhs(b: jax.Array, n: int) -> tuple[jax.Array, bool]:
    """Return b as (n, k) and whether it was a vector."""
    if b.ndim not in (1, 2) or b.shape[0] != n:
        raise ValueError(f"right-hand side must have shape ({n},) or ({n}, k); got {b.shape}")
    if b.ndim == 1:
        return b[:, None], True
    return b, False


def _substitute(b2: jax.Array, inv_diag: jax.Array, coefs: tuple, reverse: bool) -> jax.Array:
    """Banded substitution x_j = (b_j − Σ_p coefs[p]_j · x_(p-th oldest neighbour)) / d_j.

    Rows are visited in order (forward) or in reverse (backward); ``coefs[p]`` (n,) multiplies
    the p-th oldest of the bw previously solved rows (zeros before the first). The carry is
    a tuple of those bw rows, each (k,) — not a (bw, k) window that is concatenated and
    contracted with ``@``: under ``jax.vmap`` each stays a contiguous (batch, k) array and the
    update is elementwise, whereas the window's tiny contraction becomes a batched
    ``dot_general`` over strided slices, which XLA:CPU runs slowly (item 3 of "What changed
    in the hot path", ``benchmarks/README.md``).
    """
    k = b2.shape[1]

    def step(prev: tuple, inp: tuple):
        bj, inv, cs = inp
        acc = bj
        for p, c in enumerate(cs):
            acc = acc - c * prev[p]
        xj = acc * inv
        return (prev + (xj,))[1:], xj

    init = tuple(jnp.zeros((k,), b2.dtype) for _ in coefs)
    _, x = lax.scan(step, init, (b2, inv_diag, coefs), reverse=reverse)
    return x


def solve_lower_banded(lb: jax.Array, b: jax.Array) -> jax.Array:
    """Solve ``L x = b`` for a banded lower triangular L by forward substitution.

    Args:
      lb: (bw + 1, n) lower banded storage of L (e.g. from ``cholesky_banded``).
      b: (n,) or (n, k) right-hand side(s).

    Returns:
      x with the shape of b, in the result dtype of ``lb`` and ``b``.

    """
    lb, b = _inexact(lb), _inexact(b)
    bw, n = _check_banded(lb, "lb")
    b2, vec = _as_matrix_rhs(b, n)
    dtype = jnp.result_type(lb, b2)
    l_rows = _rows_from_bands(lb.astype(dtype))  # l_rows[j, p] = L[j, j - bw + p]
    b2 = b2.astype(dtype)
    coefs = tuple(l_rows[:, p] for p in range(bw))  # L[j, j - bw + p], oldest first
    x = _substitute(b2, 1.0 / l_rows[:, bw], coefs, reverse=False)
    return x[:, 0] if vec else x


def solve_upper_banded(lb: jax.Array, b: jax.Array) -> jax.Array:
    """Solve ``Lᵀ x = b`` for a banded lower triangular L by backward substitution.

    Args:
      lb: (bw + 1, n) lower banded storage of L (e.g. from ``cholesky_banded``).
      b: (n,) or (n, k) right-hand side(s).

    Returns:
      x with the shape of b, in the result dtype of ``lb`` and ``b``.

    """
    lb, b = _inexact(lb), _inexact(b)
    bw, n = _check_banded(lb, "lb")
    b2, vec = _as_matrix_rhs(b, n)
    dtype = jnp.result_type(lb, b2)
    # Column j of the bands is row j of Lᵀ: (Lᵀ)[j, j + i] = lb[i, j].
    cols = _zero_past_end(lb.astype(dtype)).T  # (n, bw + 1)
    b2 = b2.astype(dtype)
    coefs = tuple(cols[:, bw - p] for p in range(bw))  # Lᵀ[j, j + bw - p], oldest first
    x = _substitute(b2, 1.0 / cols[:, 0], coefs, reverse=True)
    return x[:, 0] if vec else x


def cho_solve_banded(lb: jax.Array, b: jax.Array) -> jax.Array:
    """Solve ``A x = b`` given the banded Cholesky factor of A.

    Args:
      lb: (bw + 1, n) lower banded Cholesky factor of A from ``cholesky_banded``.
      b: (n,) or (n, k) right-hand side(s).

    Returns:
      x = A⁻¹ b with the shape of b.

    """
    return solve_upper_banded(lb, solve_lower_banded(lb, b))


def banded_matvec(ab: jax.Array, x: jax.Array) -> jax.Array:
    """Product ``A @ x`` of a symmetric matrix in lower banded storage with x.

    Args:
      ab: (bw + 1, n) lower banded storage of the symmetric matrix A.
      x: (n,) or (n, k).

    Returns:
      A @ x with the shape of x. O(n·bw·k); no scan, only shifted elementwise products.

    """
    ab, x = _inexact(ab), _inexact(x)
    bw, n = _check_banded(ab)
    x2, vec = _as_matrix_rhs(x, n)
    dtype = jnp.result_type(ab, x2)
    ab = ab.astype(dtype)
    x2 = x2.astype(dtype)
    y = ab[0][:, None] * x2
    for i in range(1, min(bw, n - 1) + 1):
        band = ab[i, : n - i][:, None]  # A[j + i, j], j < n - i
        # Lower triangle: y[j + i] += A[j + i, j] x[j];
        # mirrored upper triangle: y[j] += A[j + i, j] x[j + i].
        y = y.at[i:].add(band * x2[: n - i])
        y = y.at[: n - i].add(band * x2[i:])
    return y[:, 0] if vec else y


def sample_banded(
    lb: jax.Array,
    key: jax.Array,
    shape: Sequence[int] = (),
    num_cols: int | None = None,
) -> jax.Array:
    """Draw samples ε ~ N(0, A⁻¹) given the banded Cholesky factor L of the precision A.

    ε = L⁻ᵀ z with z standard normal, so Cov(ε) = L⁻ᵀ L⁻¹ = (L Lᵀ)⁻¹ = A⁻¹. All samples go
    through one backward substitution with every sample as a right-hand-side column. z is
    ``chomp_jax.linalg.random.standard_normal(key, (n, prod(shape) * num_cols))``.

    Args:
      lb: (bw + 1, n) lower banded Cholesky factor of the precision matrix A.
      key: a JAX PRNG key.
      shape: static leading sample shape.
      num_cols: if given, each sample is an (n, num_cols) matrix whose columns are
        independent N(0, A⁻¹) vectors (e.g. one per joint); otherwise each sample is (n,).

    Returns:
      ``shape + (n,)`` or, with ``num_cols``, ``shape + (n, num_cols)`` samples in
      ``lb.dtype``.

    """
    lb = _inexact(lb)
    _, n = _check_banded(lb, "lb")
    shape = tuple(int(s) for s in shape)
    tail = () if num_cols is None else (int(num_cols),)
    m = 1
    for s in shape + tail:
        m *= s
    # Drawn as one (n, m) block (not (n,) + shape + tail): XLA:CPU generates random numbers
    # into a trailing axis of size 2-3 (joints) much more slowly than into a long one.
    z = standard_normal(key, (n, m), lb.dtype)
    eps = solve_upper_banded(lb, z).reshape((n,) + shape + tail)
    # Move the n axis from the front to its documented place.
    return jnp.moveaxis(eps, 0, len(shape))


def logdet_banded(lb: jax.Array) -> jax.Array:
    """Log-determinant of A from its banded Cholesky factor.

    Args:
      lb: (bw + 1, n) lower banded Cholesky factor of A.

    Returns:
      Scalar log det A = 2 Σ log L[j, j].

    """
    lb = _inexact(lb)
    _check_banded(lb, "lb")
    return 2.0 * jnp.sum(jnp.log(lb[0]))


def dense_from_banded(ab: jax.Array, symmetric: bool = True) -> jax.Array:
    """Dense matrix from lower banded storage (for tests and debugging).

    Args:
      ab: (bw + 1, n) lower banded storage.
      symmetric: if True, return the symmetric matrix A; if False, only its lower triangle
        (the dense triangular factor when ``ab`` holds a Cholesky factor).

    Returns:
      (n, n) dense matrix.

    """
    ab = jnp.asarray(ab)
    bw, n = _check_banded(ab)
    ab = _zero_past_end(ab)
    rows = jnp.arange(n)[:, None]
    cols = jnp.arange(n)[None, :]
    off = rows - cols  # offset below the diagonal
    inside = (off >= 0) & (off <= bw)
    lower = jnp.where(
        inside, ab[jnp.clip(off, 0, bw), jnp.broadcast_to(cols, (n, n))], jnp.zeros((), ab.dtype)
    )
    if not symmetric:
        return lower
    return lower + jnp.tril(lower, -1).T


def banded_from_dense(a: jax.Array, bw: int) -> jax.Array:
    """Lower banded storage of a dense matrix (reads only the lower triangle).

    Args:
      a: (n, n) matrix; entries above the diagonal and below the band are ignored.
      bw: static half bandwidth (number of sub-diagonals kept).

    Returns:
      (bw + 1, n) array ``ab`` with ``ab[i, j] = a[j + i, j]``, zeros past the end.

    """
    a = jnp.asarray(a)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"a must be a square (n, n) matrix; got {a.shape}")
    bw = int(bw)
    if bw < 0:
        raise ValueError(f"bw must be >= 0; got {bw}")
    n = a.shape[0]
    rows = []
    for i in range(bw + 1):
        k = min(i, n)
        diag = jnp.diagonal(a, offset=-i)[: n - k]
        rows.append(jnp.concatenate([diag, jnp.zeros((k,), a.dtype)]))
    return jnp.stack(rows, axis=0)
