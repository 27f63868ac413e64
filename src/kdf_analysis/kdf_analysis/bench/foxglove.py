"""The benchmark of the live view: the graph in one process (as ``kdf run``) at 1 kHz of sim
time without it, with it and nobody watching, with a client (a process of its own, as
Foxglove is) subscribed to the topics the shipped layout plots, and to every topic; each run in
a process of its own (rclpy initialised once per run)."""
import asyncio
import json
import struct
import subprocess
import sys
import time

from kdf_analysis.bench.one_process import graph_env

SIM_TOPICS = ('/joint_states', '/drivetrain_torques', '/engine_state', '/actuator_state')
# off: no live view; idle: on, no client; layout: a client on the layout's topics (what
# Foxglove subscribes to with it); every: a client on every channel.
VARIANTS = ('off', 'idle', 'layout', 'every')


def bench_live_view(quick):
    """Real-time factor of the 1 kHz graph (steady 2000 rpm, unpaced, from the sim's first
    sample to its last) in each of VARIANTS (the cost of the live view: the ratio to off),
    and the messages of the sim's topics that did not reach a client on every channel. The
    best of interleaved repeats: the least disturbed by the rest of the machine."""
    seconds, repeats = (2.0, 1) if quick else (4.0, 2)
    every = {live: [] for live in VARIANTS}
    for _ in range(repeats):
        for live, results in every.items():
            results.append(_graph(seconds, live))
    best = {live: max(r['real_time_factor'] for r in results) for live, results in every.items()}
    label = 'graph 1 kHz, live view'
    rows = [{'name': f'{label} off: real-time factor', 'figure': best['off'],
             'unit': 'sim s / wall s', 'target': '-'}]
    for live in VARIANTS[1:]:
        rows.append({'name': f'{label} {live}: real-time factor', 'figure': best[live],
                     'unit': 'sim s / wall s', 'target': '-', 'baseline': best['off'],
                     'baseline_name': 'live view off', 'ratio': best[live] / best['off']})
    sent = every['every'][0]['messages']['drivetrain_torques']
    lost = max(r['messages']['drivetrain_torques'] - r['received'].get(topic, 0)
               for r in every['every'] for topic in SIM_TOPICS)
    rows.append({'name': f'{label} every: sim messages lost', 'figure': lost,
                 'unit': f'of {sent} (worst topic)', 'target': '0'})
    return rows


def _graph(seconds, live):
    script = ('import json; from kdf_analysis.bench.foxglove import live_run; '
              f'print(json.dumps(live_run({seconds}, {live!r})))')
    out = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         check=True, env=graph_env())
    return json.loads(out.stdout.strip().splitlines()[-1])


def live_run(seconds, live):
    """One run of the in-process graph for ``bench_live_view``; ``live`` one of VARIANTS (a
    client process subscribed before the graph starts)."""
    from kdf_analysis.graph import inprocess as graph
    from kdf_analysis.live.server import layout_topics
    from kdf_analysis.nodes.foxglove_node import FoxgloveNode, started_view
    defaults = {'profile.time': [0.0], 'profile.speed_rpm': [2000.0], 'profile.load': [1.0],
                'duration': seconds, 'real_time_factor': 0.0}
    view = client = None
    extra = ()
    if live != 'off':
        view = started_view(0, 'port')
        extra = (lambda: FoxgloveNode(view=view),)
    if live in ('layout', 'every'):
        topics = sorted(view.served) if live == 'every' else sorted(layout_topics())
        if live == 'every':
            # The sim starts once the live view's taps hear it beside the analysis and the
            # controller (its start-up is not in the real-time factor): the client misses
            # nothing.
            defaults['wait_subscribers'] = 2
        client = subprocess.Popen([sys.executable, '-c', 'from kdf_analysis.bench.foxglove '
                                   f'import count_messages; count_messages({view.port}, '
                                   f'{topics!r})'], stdout=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 60
        while not all(view.served[t].channel.has_sinks() for t in topics):
            if time.monotonic() > deadline or client.poll() is not None:
                raise RuntimeError('the benchmark\'s client did not subscribe')
            time.sleep(0.05)
    try:
        _, summary = graph.run(['kdf-bench'], defaults, progress=False, extra=extra)
    finally:
        if view is not None:
            view.close()  # the client's end
    received = json.loads(client.communicate(timeout=60)[0]) if client else {}
    return {'real_time_factor': summary['stepping_real_time_factor'],
            'messages': summary['messages'], 'received': received}


def count_messages(port, topics):
    """A Foxglove WebSocket client: subscribes to the channels of ``topics`` that the server
    on ``port`` advertises and prints the messages received per topic (JSON) when the server
    closes."""
    import websockets

    async def listen():
        counts, names = {}, {}
        async with websockets.connect(f'ws://127.0.0.1:{port}', max_size=None,
                                      subprotocols=['foxglove.sdk.v1']) as ws:
            try:
                async for frame in ws:
                    if isinstance(frame, str):
                        message = json.loads(frame)
                        if message['op'] == 'advertise':
                            wanted = [c for c in message['channels'] if c['topic'] in topics]
                            names.update({c['id']: c['topic'] for c in wanted})
                            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                {'id': c['id'], 'channelId': c['id']} for c in wanted]}))
                    elif frame[0] == 1:
                        topic = names[struct.unpack_from('<I', frame, 1)[0]]
                        counts[topic] = counts.get(topic, 0) + 1
            except websockets.ConnectionClosed:
                pass
        return counts
    print(json.dumps(asyncio.run(listen())))
