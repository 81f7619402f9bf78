"""Where large tensors' memory comes from (see :func:`keep_tensor_memory`)."""
import ctypes
import ctypes.util
import sys

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False


def keep_tensor_memory() -> None:
    """Make glibc's malloc serve large blocks from its heap instead of fresh mmaps, and keep freed memory.

    PyTorch on CPU allocates each intermediate tensor with malloc; glibc hands out anything above its mmap threshold
    (128 KiB, raised only as freed mmaps come back) as fresh pages from the kernel, so most operators of a GNN step
    (edge-wise activations are about 0.8 MB per scene) paid page faults: half the CPU time was the kernel's. The
    same setting as ``robocook-planner``'s (Rust) for the same reason; measured on the width-64 bench (2 cores), a
    3-scene rollout went from about 120 to 60 ms. Process-wide, once; a no-op off glibc."""
    global _done
    if _done or not sys.platform.startswith("linux"):
        return
    _done = True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return  # not glibc (musl has no mallopt): nothing to tune
    mallopt(_M_MMAP_THRESHOLD, 256 << 20)
    mallopt(_M_TRIM_THRESHOLD, 512 << 20)
