"""Every QoS profile of the project's topics (ros.md §3.4): the one home of depths and policies.

Data topics are RELIABLE/VOLATILE: a reliable publisher serves reliable and best-effort
subscribers alike (PlotJuggler, rqt_plot and rosbag2 adapt to it). The history is deeper than
usual because the node publishes in bursts, once per 100 Hz tick: at real_time_factor 100 one
tick carries 100 ~/state messages and a catch-up tick up to twice that (node.CATCH_UP_TICKS),
so depth 200 keeps a reliable subscriber lossless. Subscribers need a similar depth (or must
take messages faster than a tick) when they follow a run far faster than real time: the
project's own subscribers (recorder, controllers, scenario driver) use SUBSCRIBER_QOS.
``af-hemo play`` publishes with the profile the bag recorded (:func:`recorded_qos`).
"""
import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_DEPTH = 200
SUBSCRIBER_DEPTH = 1000
COMMAND_DEPTH = 10

# the virtual_patient's ~/state, ~/waveforms, ~/beat, ~/events; its ~/heart_rate_command subscription
DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# ~/info: latched, a late subscriber gets the last description (publisher and subscribers).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: only the newest time matters (rclpy's own /clock subscription is best effort, depth 1).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Subscriptions to the patient's data topics (recorder, controllers, scenario driver): a deep
# queue, because faster than real time the patient can publish a burst within one executor
# round while a subscription takes one message per round; every beat must be seen.
SUBSCRIBER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIBER_DEPTH,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)
# A controller's ~/heart_rate_command publisher: only recent commands matter.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=COMMAND_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


def recorded_qos(offered: str) -> QoSProfile:
    """A publisher QoS from a channel's ``offered_qos_profiles`` (as rosbag2's player adapts
    it: reliable unless a publisher was best effort; transient_local only if all were)."""
    try:
        profiles = [p for p in (yaml.safe_load(offered) or []) if isinstance(p, dict)]
    except yaml.YAMLError:
        profiles = []
    if not profiles:
        return QoSProfile(depth=DATA_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    best_effort = any(str(p.get('reliability')) in ('best_effort', '2') for p in profiles)
    latched = all(str(p.get('durability')) in ('transient_local', '1') for p in profiles)
    depths = [int(p.get('depth') or 0) for p in profiles]
    depth = max(depths) if max(depths) > 0 else (1 if latched else DATA_DEPTH)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
