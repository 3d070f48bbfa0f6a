"""Channel life cycles a client lives through, and the repair of subscriptions foxglove-sdk drops.

* a client connected before the patient appears: the patient's channels are added while the
  client is connected, the case in which foxglove-sdk 0.30.3 can refuse the client's immediate
  subscribe (bridge/lost_subscriptions.py);
* a patient restarted while a client stays connected;
* the repair itself, with the bridge in this process: the SDK's report of a refused subscribe
  (checked against the real SDK) makes the bridge re-advertise that channel, and the client,
  which believed itself subscribed, subscribes again and gets data.
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
import threading

import rclpy
from rclpy.executors import SingleThreadedExecutor

from af_hemo_ros.ros.bridge.lost_subscriptions import SDK_LOGGER, LostSubscriptionWatch
from af_hemo_ros.ros.bridge.server import FoxgloveBridge
from dashboard_helpers import drain, patients_and_bridge
from foxglove_client import FoxgloveClient
from ros_helpers import managed_process

NAMESPACE = '/lifebed'
STATE = f'{NAMESPACE}/virtual_patient/state'
BEAT = f'{NAMESPACE}/virtual_patient/beat'
START_TIMEOUT_S = 60.0      # a patient process on a loaded machine (model load included)


def patient(*args: str):
    return managed_process(['virtual_patient', *args, '--ros-args', '-r', f'__ns:={NAMESPACE}',
                            '-p', 'publish_clock:=false'])


def any_message(_data) -> bool:
    return True


def test_a_client_connected_before_the_patient_appears_gets_its_state_and_beats():
    with patients_and_bridge(patients=()) as (url, _monitor, _procs):
        async def body():
            async with FoxgloveClient(url) as client:
                await client.wait_until(lambda: client.server_info, 10, 'serverInfo')
                assert client.channel(STATE) is None
                with patient() as proc:
                    drain(proc)
                    await client.wait_for_topics([STATE, BEAT], START_TIMEOUT_S)
                    state = await client.subscribe(STATE)       # at once, as the Foxglove app does
                    beat = await client.subscribe(BEAT)
                    assert (await client.next_matching(state, any_message, 30)).data.t_sim_s >= 0.0
                    assert (await client.next_matching(beat, any_message, 30)).data.rr_s > 0.0
        asyncio.run(body())


def test_a_patient_restarted_under_a_connected_client_is_served_again():
    with patients_and_bridge(patients=()) as (url, _monitor, _procs):
        async def body():
            async with FoxgloveClient(url) as client:
                with patient() as first:
                    drain(first)
                    await client.wait_for_topics([STATE], START_TIMEOUT_S)
                    state = await client.subscribe(STATE)
                    assert (await client.next_matching(state, any_message, 30)).data.met == 1.0
                # the first patient has exited; the second is told apart by its MET
                with patient('--met', '3') as second:
                    drain(second)
                    got = await client.next_matching(state, lambda m: m.met == 3.0, START_TIMEOUT_S)
                    assert got.data.t_sim_s >= 0.0
        asyncio.run(body())


@contextlib.contextmanager
def bridge_in_process(discovery_period_s: float = 0.2):
    """A FoxgloveBridge spun on a thread of this process, so the SDK's log is this process's."""
    context = rclpy.context.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    bridge = FoxgloveBridge(context, port=0, discovery_period_s=discovery_period_s)
    executor.add_node(bridge.node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        yield bridge
    finally:
        executor.shutdown(timeout_sec=5.0)
        spinner.join(timeout=10.0)
        bridge.close()
        rclpy.try_shutdown(context=context)


def test_a_subscription_the_sdk_refused_is_restored_by_re_advertising_the_channel():
    with patient() as proc, bridge_in_process() as bridge:
        drain(proc)
        url = f'ws://127.0.0.1:{bridge.port}'
        watch = LostSubscriptionWatch()

        async def body():
            async with FoxgloveClient(url) as client:
                await client.wait_for_topics([STATE], START_TIMEOUT_S)
                # 1. the SDK reports a refused subscribe the way the watcher reads it
                watch.install()
                try:
                    await client.send({'op': 'subscribe', 'subscriptions': [{'id': 999, 'channelId': 987654}]})
                    await client.wait_until(lambda: any(s['message'] == 'Unknown channel ID: 987654'
                                                        for s in client.statuses), 10, 'the refusal')
                    assert watch.take() == {987654}     # logged before the status was sent
                finally:
                    watch.remove()
                # 2. a client left believing it is subscribed (the server never registered it),
                #    and the SDK's report of that refusal for the served ~/state channel
                lost = client.channel(STATE)['id']
                state = await client.subscribe(STATE, send=False)
                logging.getLogger(SDK_LOGGER).error(
                    'Client 127.0.0.1:1 attempted to subscribe to unknown channel: %d', lost)
                await client.wait_until(lambda: (client.channel(STATE) or {}).get('id', lost) != lost,
                                        10, 'the channel re-advertised')
                assert (await client.next_matching(state, any_message, 30)).data.t_sim_s >= 0.0
                # one re-advertise for the reported loss, plus one for every real refusal the
                # SDK sent us meanwhile (under load our resubscribe can hit its advertise race
                # again: seen once with two CPU burners) — and none for the unknown channel 987654
                raced = sum(s['message'].startswith('Unknown channel ID: ')
                            and s['message'] != 'Unknown channel ID: 987654' for s in client.statuses)
                assert bridge.counts['readvertised'] == 1 + raced
                assert client.resubscribed == bridge.counts['readvertised']
        asyncio.run(body())
