"""The one decorator of every compiled function: nopython, GIL released, cached on disk, NumPy's float semantics.

``error_model='numpy'``: x / 0 gives inf or nan as the NumPy core's arrays do (the NaN firewall sees them), not a
ZeroDivisionError. No fastmath: the two backends must agree to rounding, and the same seed must give the same image
bit for bit.

No reference counting (``_nrt=False``): the kernels only read and write arrays their caller owns and allocate
nothing, and numba's atomic increments and decrements of every array at every call and tuple access cost more than
the physics (measured on a floor under a lamp: 800 ns per vertex with them, 170 without; a ray that escapes to a
black world 540 ns and 11). A kernel that needed an array, list or other heap object of its own would not compile.
Tests that gather results into new arrays wrap the kernels in ``loop``, which keeps numba's runtime.
The cache lives where NUMBA_CACHE_DIR points (the add-on sets it to the extension's user folder, the
tests to a folder of the venv) or beside the sources.
"""
import numba

from . import _configure_cache

_configure_cache()      # before any @kernel function compiles or loads
kernel = numba.njit(nogil=True, cache=True, error_model="numpy", _nrt=False)

# For a stage's own small steps, called once per row from one compiled loop: inlined into it at numba's level, so
# the records they read cross no call (their arrays are not counted again per step).
step = numba.njit(nogil=True, cache=True, error_model="numpy", inline="always", _nrt=False)

# For the tests' loops over rows that allocate their outputs: numba's runtime on (the kernels they call need none).
loop = numba.njit(nogil=True, cache=True, error_model="numpy")
