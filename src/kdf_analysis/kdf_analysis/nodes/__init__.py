"""The analysis node (live order tracking) and the replay node (a bag into the graph)."""
