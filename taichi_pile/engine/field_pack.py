"""Many Taichi fields read into numpy, or written from it, in one kernel launch.

`Field.to_numpy()` compiles a kernel for every field it meets: the 86 fields of a Simulation
took 5 s to compile at the first checkpoint of a run (1.5 s to load from the kernel cache
later), in the middle of the stepping. Here one kernel copies every field into one flat
buffer per dtype (and one copies them back): 1.5 s to compile, once a Simulation.

The arrays have the shapes `to_numpy()` gives: the field's shape, then (n,) for a vector or an
n x 1 matrix, (n, m) for a matrix.
"""


import math

import numpy as np
import taichi as ti
from taichi.lang.field import Field
from taichi.lang.matrix import MatrixField

DTYPES = (ti.f64, ti.i32, ti.i8, ti.i64)
NUMPY = (np.float64, np.int32, np.int8, np.int64)


def _element(f: Field) -> tuple[tuple[int, ...], bool]:
    """The element shape of f as to_numpy() lays it out, and whether it is indexed [e, 0]."""
    if not isinstance(f, MatrixField):
        return (), False
    if f.m == 1:  # a vector, or an n x 1 matrix (to_numpy drops the 1)
        return (f.n,), f.ndim == 2
    return (f.n, f.m), False


def _strides(shape: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(math.prod(shape[d + 1:]) for d in range(len(shape)))


class FieldPack:
    """read(): every field as a numpy array, keyed as given; write(arrays): the reverse."""

    def __init__(self, fields: dict[str, Field]):
        self.sizes = [0] * len(DTYPES)
        self.specs = []  # (name, field, dtype group, offset, shape, element shape, [e, 0])
        for name, f in fields.items():
            if f.dtype not in DTYPES:
                raise TypeError(f"field {name}: dtype {f.dtype} is not one of {DTYPES}")
            group = DTYPES.index(f.dtype)
            element, column = _element(f)
            self.specs.append((name, f, group, self.sizes[group], tuple(f.shape), element, column))
            self.sizes[group] += math.prod(f.shape) * math.prod(element)
        self._read, self._write = _copy_kernel(self.specs, True), _copy_kernel(self.specs, False)

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Each field's array shape, as read() returns it."""
        return {name: shape + el for name, _f, _g, _off, shape, el, _c in self.specs}

    def read(self) -> dict[str, np.ndarray]:
        buffers = [np.zeros(max(size, 1), dtype=t) for size, t in zip(self.sizes, NUMPY)]
        self._read(*buffers)
        return {name: buffers[g][off:off + math.prod(shape) * math.prod(el)].reshape(shape + el)
                for name, _f, g, off, shape, el, _c in self.specs}

    def write(self, arrays: dict[str, np.ndarray]) -> None:
        buffers = [np.zeros(max(size, 1), dtype=t) for size, t in zip(self.sizes, NUMPY)]
        for name, _f, g, off, shape, el, _c in self.specs:
            buffers[g][off:off + math.prod(shape) * math.prod(el)] = np.asarray(arrays[name]).ravel()
        self._write(*buffers)


def _copy_kernel(specs, reading: bool):
    """One kernel copying every field of `specs` into the buffers (reading) or back (each
    field's loop unrolled at compile time)."""

    # unrolled in chunks of 32: Taichi warns of the compile time of a longer static loop, which
    # here is the point (one loop a field, the price of one kernel for all)
    chunks = [specs[k:k + 32] for k in range(0, len(specs), 32)]

    @ti.kernel
    def copy(b0: ti.types.ndarray(), b1: ti.types.ndarray(), b2: ti.types.ndarray(), b3: ti.types.ndarray()):
        buffers = ti.static((b0, b1, b2, b3))
        for c in ti.static(range(len(chunks))):
            for s in ti.static(range(len(chunks[c]))):
                _copy_field(chunks[c][s], buffers, reading)

    return copy


@ti.func
def _copy_field(spec: ti.template(), buffers: ti.template(), reading: ti.template()):
    _name, f, g, off, shape, el, column = ti.static(spec)
    size = ti.static(math.prod(el))
    if ti.static(len(shape) == 0):
        for e in ti.static(range(size)):
            _copy(f, None, el, column, e, buffers[g], off + e, reading)
    else:
        for I in ti.grouped(f):
            base = off + _linear(I, ti.static(_strides(shape))) * size
            for e in ti.static(range(size)):
                _copy(f, I, el, column, e, buffers[g], base + e, reading)


@ti.func
def _linear(I, strides: ti.template()):
    k = 0
    for d in ti.static(range(len(strides))):
        k += I[d] * strides[d]
    return k


@ti.func
def _copy(f: ti.template(), I: ti.template(), el: ti.template(), column: ti.template(), e: ti.template(),
          buffer: ti.template(), k, reading: ti.template()):
    """Element e (row-major) of f[I], a scalar, a vector or a matrix, to buffer[k] or back."""
    if ti.static(reading):
        if ti.static(len(el) == 0):
            buffer[k] = f[I]
        elif ti.static(len(el) == 1 and not column):
            buffer[k] = f[I][e]
        elif ti.static(len(el) == 1):
            buffer[k] = f[I][e, 0]
        else:
            buffer[k] = f[I][e // el[1], e % el[1]]
    else:
        if ti.static(len(el) == 0):
            f[I] = buffer[k]
        elif ti.static(len(el) == 1 and not column):
            f[I][e] = buffer[k]
        elif ti.static(len(el) == 1):
            f[I][e, 0] = buffer[k]
        else:
            f[I][e // el[1], e % el[1]] = buffer[k]
