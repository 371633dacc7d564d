"""The replication planner: the power of each psychophysical design to find the
smoother's effect in a human replication of Table 2 (``study``, ``report``, ``figure``)."""
