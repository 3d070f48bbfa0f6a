"""QoS profiles of the virtual_patient's topics (ros.md §3.4).

Data topics are RELIABLE/VOLATILE: a reliable publisher serves reliable and best-effort
subscribers alike (PlotJuggler, rqt_plot and rosbag2 adapt to it). The history is deeper than
usual because the node publishes in bursts, once per 100 Hz tick: at real_time_factor 100 one
tick carries 100 ~/state messages and a catch-up tick up to twice that (node.MAX_TICKS_PER_TICK),
so depth 200 keeps a reliable subscriber lossless. Subscribers need a similar depth (or must
take messages faster than a tick) when they follow a run far faster than real time.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_DEPTH = 200

# ~/state, ~/waveforms, ~/beat, ~/events; also the ~/heart_rate_command subscription
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# ~/info: latched, a late subscriber gets the last description.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: only the newest time matters (rclpy's own /clock subscription is best effort, depth 1).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
