"""One BLAS thread per simulator process."""


def limit_blas_threads():
    """One BLAS thread in this process (numpy's and scipy's OpenBLAS), for the simulator's users.

    Re-basing on a speed change does LAPACK work of some 40 ms. With OpenBLAS's default of one thread per
    core, its threads spin at barriers and, on a machine whose cores are busy, a basis took about a
    second of wall time and stalled the stream (bench_multi_axle, one axle at load 3-4: 7 overruns and
    a block 2 s late per 60 s with two speed changes; with one thread 0 overruns and 8.6 ms). Offline,
    a 306x306 eigen-decomposition took 151 ms with the default threads against 47 ms with one at load 3-5.
    The simulator's own threads are the parallelism. Loads numpy and scipy.linalg first: threadpoolctl
    limits the BLAS libraries already loaded.
    """
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits
    threadpool_limits(limits=1, user_api='blas')
