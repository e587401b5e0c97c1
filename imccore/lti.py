"""Small, fast rational-function algebra in ``s`` (numpy polynomials, highest power first).

python-control's objects are convenient but slow to build; the core works on plain coefficient
arrays and converts to :class:`control.TransferFunction` only at its edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def as_poly(p: ArrayLike) -> FloatArray:
    """Coefficients as a 1-D float array with leading zeros removed (never empty)."""
    if isinstance(p, np.ndarray) and p.dtype == np.float64 and p.ndim == 1 and p.size and p[0] != 0.0:
        return p  # already trimmed: the common case, without a copy
    arr = np.asarray(p, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.ndim == 1 and arr.size and arr[0] != 0.0:
        return arr
    nonzero = np.flatnonzero(arr)
    if nonzero.size == 0:
        return np.zeros(1)
    return arr[nonzero[0]:]


def poly_mul(*polys: ArrayLike) -> FloatArray:
    """Product of polynomials."""
    if not polys:
        return np.ones(1)
    out = np.array(polys[0], dtype=float, ndmin=1)  # a copy: the result never aliases an argument
    for p in polys[1:]:
        out = np.convolve(out, np.asarray(p, dtype=float))
    return as_poly(out)


def poly_add(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Sum of two polynomials of any degrees."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    out = np.zeros(max(a.size, b.size))
    out[out.size - a.size:] += a
    out[out.size - b.size:] += b
    return as_poly(out)


def poly_sub(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Difference ``a - b`` of two polynomials."""
    return poly_add(a, -np.asarray(b, dtype=float))


def poly_pow(p: ArrayLike, n: int) -> FloatArray:
    """``p**n`` for an integer ``n >= 0``."""
    out = np.ones(1)
    for _ in range(n):
        out = np.convolve(out, np.asarray(p, dtype=float))
    return as_poly(out)


def lowest_order(p: ArrayLike, tol: float = 0.0) -> int:
    """Multiplicity of the root at ``s = 0``: number of trailing (near-)zero coefficients."""
    arr = as_poly(p)
    limit = tol * float(np.max(np.abs(arr))) if tol else 0.0
    k = 0
    while k < arr.size - 1 and abs(arr[arr.size - 1 - k]) <= limit:
        k += 1
    return k


def drop_s_factors(p: ArrayLike, k: int) -> FloatArray:
    """Divide ``p`` by ``s**k`` exactly, assuming its ``k`` lowest coefficients vanish."""
    arr = as_poly(p)
    return arr if k == 0 else as_poly(arr[: arr.size - k])


@dataclass(frozen=True)
class Rational:
    """A rational transfer function ``num(s) / den(s)``.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first.
    """

    num: FloatArray
    den: FloatArray

    @classmethod
    def of(cls, num: ArrayLike, den: ArrayLike = (1.0,)) -> Rational:
        """Build from coefficient sequences, normalising so that ``den`` is monic-free but trimmed."""
        return cls(as_poly(num), as_poly(den))

    def __mul__(self, other: Rational) -> Rational:
        return Rational(poly_mul(self.num, other.num), poly_mul(self.den, other.den))

    def __call__(self, s: ArrayLike) -> NDArray[np.complex128]:
        s_arr = np.asarray(s, dtype=complex)
        value = np.asarray(np.polyval(self.num, s_arr) / np.polyval(self.den, s_arr), dtype=np.complex128)
        return value

    def inverse(self) -> Rational:
        """``1 / self``."""
        return Rational(self.den, self.num)

    @property
    def relative_degree(self) -> int:
        """``deg(den) - deg(num)``; negative for an improper function."""
        return int(self.den.size - self.num.size)

    @property
    def dc_gain(self) -> float:
        """Value at ``s = 0`` (``inf`` if there is a pole at the origin)."""
        d0 = self.den[-1]
        return float(self.num[-1] / d0) if d0 != 0 else float("inf")

    def to_control(self):  # -> control.TransferFunction; python-control ships no type stubs
        """The python-control transfer function of this rational function."""
        import control

        return control.tf(self.num.tolist(), self.den.tolist())

    def normalized(self) -> Rational:
        """The same function with ``den``'s leading coefficient equal to one."""
        lead = self.den[0]
        return Rational(self.num / lead, self.den / lead)


def state_space(num: ArrayLike, den: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Controllable-canonical realisation ``(A, B, C, D)`` of a proper ``num/den``.

    Raises
    ------
    ValueError
        If the function is improper (internal misuse, never user input).
    """
    num_arr, den_arr = as_poly(num), as_poly(den)
    if num_arr.size > den_arr.size:
        raise ValueError("improper transfer function has no state-space realisation")
    num_arr, den_arr = num_arr / den_arr[0], den_arr / den_arr[0]
    n = den_arr.size - 1
    num_arr = np.pad(num_arr, (n + 1 - num_arr.size, 0))
    d = num_arr[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
    a = np.zeros((n, n))
    a[0, :] = -den_arr[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = (num_arr[1:] - d * den_arr[1:]).reshape(1, n)
    return a, b, c, np.array([[d]])
