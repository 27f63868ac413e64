"""The benchmarks of ``kdf bench``: ``suite`` (the list and the table), ``compute`` (the
computations without ROS), ``one_process`` and ``three_processes`` (the graph)."""
