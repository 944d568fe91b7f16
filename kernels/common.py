"""Small kernels and functions every env uses."""

import warp as wp


@wp.kernel
def advance_counter(counter: wp.array[wp.int32]):
    """One more draw of a counter-based random stream (seeded by (seed, counter, index))."""
    counter[0] = counter[0] + 1


@wp.func
def is_diverged(body_state: wp.array2d[wp.float32], row: int) -> bool:
    """A non-finite simulation state (the first position, its height, the last value)."""
    return not (wp.isfinite(body_state[row, 0]) and wp.isfinite(body_state[row, 2])
                and wp.isfinite(body_state[row, body_state.shape[1] - 1]))
