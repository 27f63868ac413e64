"""The graph in one process (sim, controller, analysis on one executor) and the main job."""
