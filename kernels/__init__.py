import os
import sys

import warp as wp

# no per-module compile chatter in user-facing output (Warp 1.19 logs module loads at INFO)
wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING


def _cuda_driver_loadable() -> bool:
    import ctypes

    for name in ("libcuda.so", "libcuda.so.1"):  # what Warp's runtime tries (warp/native/cuda_util.cpp)
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            pass
    return False


def _init_without_the_cuda_warning() -> None:
    """Warp's runtime prints "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver" from C
    (straight to the stderr file descriptor) when it initialises on a machine without a GPU driver,
    where warpduel runs on the CPU as designed. There, Warp is initialised now with that descriptor
    pointed at /dev/null for the call; with a driver, Warp initialises when first used, as it would."""
    if not sys.platform.startswith("linux") or _cuda_driver_loadable():
        return
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        wp.init()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_init_without_the_cuda_warning()
