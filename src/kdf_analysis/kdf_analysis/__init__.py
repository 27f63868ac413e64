"""kdf_analysis: order tracking (live node and offline), bags, plots, and the ``kdf``
command line that starts the graph.

The modules other than ``analysis_node`` and ``cli`` are pure Python (no rclpy)."""
