import warp as wp

# no per-module compile chatter in user-facing output (Warp 1.19 logs module loads at INFO)
wp.config.quiet = True
wp.config.log_level = wp.LOG_WARNING
