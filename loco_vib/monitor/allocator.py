"""The monitor process keeps the memory it frees (glibc malloc), instead of taking it fresh from the
kernel at every window.

Every window allocates and frees arrays of 0.1-4 MB (a window set's Welch segments and their spectra,
the order spectrum, the envelope). glibc serves a request above its mmap threshold (128 kB at first,
then raised to the largest block freed so far) with a new mmap, and gives the top of the heap back
to the kernel when more than its trim threshold is free there; either way the next window's arrays
are new pages, which the kernel zero-fills on first touch. That page work was some 20 % of the
monitor's CPU on a drive cycle (README_PART, bench_monitor_ref): 11.4 against 9.0 % of one core over
acceleration_run with the thresholds below, set in the process environment, at load 6. With them,
blocks up to MMAP_THRESHOLD_BYTES come from the heap and up to TRIM_THRESHOLD_BYTES of freed memory
stay mapped for the next window: the resident size stays at the process's peak (the monitor's
working set, a few tens of MB) instead of falling between windows.

Called by the monitor node's and ``loco-vib analyze``'s start-up, not by the library: it is a
setting of the whole process.
"""
import ctypes
import ctypes.util

M_TRIM_THRESHOLD = -1           # glibc <malloc.h>
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024     # glibc's largest (HEAP_MAX / 2 on 64 bit): 32 MiB
TRIM_THRESHOLD_BYTES = 128 * 1024 * 1024


def keep_freed_memory():
    """Set glibc's mmap threshold to MMAP_THRESHOLD_BYTES and its trim threshold to
    TRIM_THRESHOLD_BYTES for this process. Returns True when both were set, False where the C library
    has no mallopt (not glibc: nothing changes)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(M_TRIM_THRESHOLD,
                                                                                    TRIM_THRESHOLD_BYTES))
