"""Pairs each tag feature vector with the human's sticks at that moment: the demonstration
dataset (thesis §5.2.6). A Python operator in dataflows/sim-collect.yaml.

Writes ``params.out`` (.npz: ``features`` N×8, ``actions`` N×3 as forward, left, yaw in
fractions of full stick, ``episodes`` N) after every episode, so a stopped flow loses nothing.
Samples are kept only while an episode runs and the tag is in view.
"""

import os

import numpy as np

from hitl_flow import Node, log

FORWARD, LEFT, YAW = 0, 1, 3  # HumanInput.axes order: forward, left, up, yaw

with Node.from_env() as node:
    out_path = node.params.get("out", "demos.npz")
    features_in = node.input("features")
    human_in = node.input("human")
    episode_in = node.input("episode")
    features, actions, episodes = [], [], []
    human = None
    # Samples are recorded while an episode runs; -1 marks those of an episode whose start this
    # operator did not see (it joined late), relabelled when that episode ends.
    episode = -1

    def save():
        os.makedirs(os.path.dirname(os.path.abspath(out_path)), exist_ok=True)
        tmp = out_path + ".tmp.npz"
        np.savez(
            tmp,
            features=np.asarray(features, dtype=np.float32).reshape(-1, 8),
            actions=np.asarray(actions, dtype=np.float32).reshape(-1, 3),
            episodes=np.asarray(episodes, dtype=np.int64),
        )
        os.replace(tmp, out_path)

    while node.running:
        event = episode_in.recv(timeout=0.0)
        if event is not None:
            if event["kind"] == "started":
                episode = event["episode_id"]
            else:
                episodes[:] = [event["episode_id"] if e == -1 else e for e in episodes]
                episode = None
                save()
                log(node.name, f"{len(features)} samples after episode {event['episode_id']}")
        h = human_in.recv(timeout=0.0)
        if h is not None:
            human = h
        f = features_in.recv(timeout=0.02)
        if f is None or episode is None or human is None or not f["valid"]:
            continue
        axes = human["axes"] + [0.0] * 4
        features.append(f["values"][:8])
        actions.append([axes[FORWARD], axes[LEFT], axes[YAW]])
        episodes.append(episode)
    save()
    log(node.name, f"wrote {len(features)} samples to {out_path}")
