"""Motion capture: readers, retargeting, mirroring, clips."""
