"""road2track_core: what several road2track packages share, in plain Python (no rclpy, no nodes).

Node packages depend on this library and never on each other's internals; the import graph is
checked by ``test/test_import_graph.py``.
"""
