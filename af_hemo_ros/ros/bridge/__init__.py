"""A Foxglove WebSocket server for every patient on the ROS domain (``af-hemo bridge``).

``server.FoxgloveBridge`` discovers topics, services and parameter-carrying nodes on the domain
and serves them over the Foxglove WebSocket protocol (foxglove-sdk, subprotocol
``foxglove.sdk.v1``): topics as ``cdr`` channels with their ``ros2msg`` schema (the same text as
in the MCAP files), ``/clock`` as server time, parameters with foxglove_bridge's naming
(``/virtual_patient.met``), services and client publishing. See docs/dashboards.md.
"""
