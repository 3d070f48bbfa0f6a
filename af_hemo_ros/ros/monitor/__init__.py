"""The bedside-monitor web page (``af-hemo monitor``): static files + a tiny HTTP server.

ROS-free: the page gets everything from the Foxglove WebSocket server (``af-hemo bridge``)
directly in the browser; this package only serves the files and tells the page where the
server is (``/config.json``).
"""
