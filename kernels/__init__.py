import warp as wp

wp.config.quiet = True  # no per-module compile chatter in user-facing output
