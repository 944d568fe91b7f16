"""warpduel's envs behind the interfaces other RL libraries speak (each adapter needs its library:
an optional extra, imported only by the adapter)."""
