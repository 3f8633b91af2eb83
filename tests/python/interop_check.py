"""Every message type between Python and Rust, both ways (tests/python_interop.rs runs it).

Each type exists here as a Python user writes it: a dict, floats as Python floats (cbor2 sends
them as doubles, NaN and the infinities as half floats). The Rust side holds the same values
as its structs. Each is sent twice: as written, through the SDK's output, and "hostile": every
0.5 made NaN, every 1.5 +inf and every -1.5 -inf, sent raw on the output's key as any peer
could (the SDK itself refuses to send a non-finite value, which is checked too). Rust sends its
two versions as well; this script compares what arrives field by field and reports every
difference.
"""

import math
import sys
import time

import cbor2

from hitl_flow import MAX_HOPS, Node, chain_of, extended, log

U64_MAX = 2**64 - 1


def velocity(vx, vy, vz, yaw):
    return {"vx_m_s": vx, "vy_m_s": vy, "vz_m_s": vz, "yaw_rate_rad_s": yaw}


CHAIN = {
    "origin_ns": 1,
    "hops": [
        {"operator": "sim", "seq": U64_MAX, "received_ns": 0, "sent_ns": 2},
        {"operator": "apriltag", "seq": 3, "received_ns": 3, "sent_ns": U64_MAX},
    ],
}

# Floats are exact in f32 (binary fractions), so a value is the same on both sides.
MESSAGES = {
    "Tick": {"count": U64_MAX, "payload": b"\x00\x01\xff"},
    "Image": {"width": 2, "height": 1, "encoding": "rgb8", "data": bytes(range(6)), "chain": CHAIN},
    "Imu": {"accel_m_s2": [0.5, -1.5, 9.75], "gyro_rad_s": [1.5, 0.125, -0.25]},
    "Pose": {"position_m": [0.5, 1.5, -1.5], "orientation": [1.0, 0.0, -0.0, 0.25]},
    "Gaze": {"x": 0.5, "y": 1.5, "valid": True, "confidence": -1.5},
    "FilteredGaze": {"x": 0.5, "y": 1.5, "valid": True, "label": "fixation", "fixation": U64_MAX, "velocity_deg_s": 1.5},
    "VehicleState": {
        "mode": "velocity",
        "velocity_body_m_s": [0.5, -1.5, 0.0],
        "altitude_m": 1.5,
        "battery_fraction": 0.5,
        "last_command_source": "policy",
        "watchdog_active": False,
        "episode_id": U64_MAX,
        "collided": True,
        "command_stamp_ns": 41,
        "command_handled_ns": U64_MAX,
    },
    "VehicleCommand": {
        "mode": "velocity",
        "velocity": velocity(0.5, 1.5, -1.5, 0.25),
        "source": "human",
        "chain": CHAIN,
    },
    "TagDetections": {
        "image_seq": U64_MAX,
        "image_width": 640,
        "image_height": 480,
        "detections": [
            {
                "id": 3,
                "family": "tag36h11",
                "corners_px": [[0.5, 1.5], [-1.5, 4.0], [5.0, 6.0], [7.0, 8.0]],
                "center_px": [4.0, 1.5],
                "decision_margin": 0.5,
            }
        ],
    },
    "Features": {
        "source_seq": 41,
        "values": [0.5, 1.5, -1.5, 0.0, 2.0**-140, 2.0**127],
        "names": ["a", "b", "c", "d", "subnormal", "huge"],
        "valid": True,
        "chain": CHAIN,
    },
    "PolicyAction": {
        "action": [0.5, -1.5, 1.5, 0.25],
        "model_id": "0123456789ab",
        "input_seq": U64_MAX,
        "inference_us": 4294967295,
        "uncertainty": 0.5,
        "chain": CHAIN,
    },
    "PolicyInfo": {
        "model_id": "0123456789ab",
        "model_name": "model.onnx",
        "input_names": ["features"],
        "output_names": ["action"],
        "loaded_at_ns": U64_MAX,
        "shadow_model_id": None,
    },
    "ModelFile": {
        "model_id": "0123456789ab",
        "model_name": "model.onnx",
        "source": "models/model.onnx",
        "onnx": bytes([8, 1, 0, 0xFF]),
    },
    "HumanInput": {
        "axes": [0.5, 1.5, -1.5, 0.0],
        "buttons": [True, False],
        "deadman": True,
        "estop": False,
        "chain": CHAIN,
    },
    "TaskStatus": {"episode_id": 9, "outcome": "target_lost", "elapsed_s": 1.5, "detail": "lost the tag"},
    "EpisodeEvent": {
        "episode_id": U64_MAX,
        "kind": "intervention_started",
        "outcome": "running",
        "episode_kind": "rollout",
        "cause": "stick_override",
    },
    "ControlTick": {
        "tick_id": U64_MAX,
        "state": "Autonomous",
        "episode_id": 3,
        "source": "policy",
        "deadman": True,
        "human_command": velocity(0.5, 0.0, 0.0, 0.0),
        "policy_command": velocity(1.5, -1.5, 0.25, 0.5),
        "executed_command": velocity(1.5, -1.5, 0.25, 0.5),
        "intervention": False,
        "intervention_cause": "none",
        "episode_kind": "rollout",
        "human_stamp_ns": U64_MAX,
        "human_received_ns": 0,
        "command_seq": U64_MAX,
        "command_chain": CHAIN,
    },
}

HOSTILE = {0.5: math.nan, 1.5: math.inf, -1.5: -math.inf}


def hostile(value):
    """``value`` with every 0.5 → NaN, 1.5 → +inf, -1.5 → -inf (the Rust side does the same)."""
    if isinstance(value, float):
        return HOSTILE.get(value, value)
    if isinstance(value, dict):
        return {k: hostile(v) for k, v in value.items()}
    if isinstance(value, list):
        return [hostile(v) for v in value]
    return value


def differences(expected, got, path=""):
    """Every field where ``got`` is not ``expected`` (NaN equals NaN; an int equals its float)."""
    if isinstance(expected, dict):
        if not isinstance(got, dict):
            return [f"{path or '.'}: expected a map, got {got!r}"]
        found = []
        for key in sorted(set(expected) | set(got)):
            if key == "header" and not path:
                continue
            if key not in got:
                found.append(f"{path}.{key}: missing")
            elif key not in expected:
                found.append(f"{path}.{key}: unexpected {got[key]!r}")
            else:
                found += differences(expected[key], got[key], f"{path}.{key}")
        return found
    if isinstance(expected, list):
        if not isinstance(got, list) or len(got) != len(expected):
            return [f"{path}: expected {expected!r}, got {got!r}"]
        return [d for i, (e, g) in enumerate(zip(expected, got)) for d in differences(e, g, f"{path}[{i}]")]
    if isinstance(expected, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        if math.isnan(expected) and math.isnan(got):
            return []
        return [] if float(got) == expected else [f"{path}: expected {expected!r}, got {got!r}"]
    if type(expected) is not type(got) or expected != got:
        return [f"{path}: expected {expected!r}, got {got!r}"]
    return []


def provenance_problems() -> list:
    """The SDK's chain rules, as the Rust SDK's: the hop bound and the operator name bound."""
    problems = []
    long = {"origin_ns": 5, "hops": [{"operator": f"op{i}", "seq": i} for i in range(20)]}
    chain = extended(long, {"operator": "x" * 100, "seq": 99, "received_ns": 1, "sent_ns": 2})
    if len(chain["hops"]) != MAX_HOPS or chain["hops"][0]["operator"] != "op0":
        problems.append(f"provenance: a long chain keeps {len(chain['hops'])} hops from {chain['hops'][0]}")
    if chain["hops"][-1]["operator"] != "x" * 64 or chain["hops"][1]["operator"] != "op6":
        problems.append(f"provenance: kept {[h['operator'] for h in chain['hops']]}")
    started = chain_of({"header": {"seq": 1, "stamp_ns": 42}})
    if started != {"origin_ns": 42, "hops": []}:
        problems.append(f"provenance: a chainless message starts {started}")
    return problems


def main() -> int:
    with Node.from_env() as node:
        inputs = [node.input(name) for name in MESSAGES]
        outputs = {name: node.output(name) for name in MESSAGES}
        raw = {name: node.session.declare_publisher(f"hitl/{node.flow}/{node.name}/{name}") for name in MESSAGES}
        for name, message in MESSAGES.items():
            if not outputs[name].wait_for_subscribers(30.0):
                log(node.name, f"nobody subscribed to {name}")
                return 1
            outputs[name].send(message)
            body = hostile(message)
            body["header"] = {"seq": U64_MAX, "stamp_ns": U64_MAX}
            raw[name].put(cbor2.dumps(body))

        problems = []
        problems += provenance_problems()
        # The SDK's own output refuses what is not finite: counted, never sent (Rust checks
        # that nothing more than the two versions arrived).
        refused = outputs["Gaze"]
        refused.send(hostile(MESSAGES["Gaze"]))
        if refused.non_finite != 1:
            problems.append(f"Gaze: the SDK output sent a NaN (refused {refused.non_finite})")
        deadline = time.monotonic() + 30.0
        for input_ in inputs:
            # Rust sends the plain one, then the hostile one; accept them in either order.
            wanted = {"plain": MESSAGES[input_.name], "hostile": hostile(MESSAGES[input_.name])}
            for _ in range(2):
                got = input_.recv(timeout=max(0.0, deadline - time.monotonic()))
                if got is None:
                    problems.append(f"{input_.name}: only {2 - len(wanted)} of 2 arrived")
                    break
                matches = [k for k, want in wanted.items() if not differences(want, got)]
                if matches:
                    wanted.pop(matches[0])
                else:
                    for kind, want in wanted.items():
                        problems += [f"{input_.name} ({kind}){d}" for d in differences(want, got)]
                    break
        for problem in problems:
            log(node.name, f"mismatch: {problem}")
        log(node.name, f"interop: {len(MESSAGES)} types checked, {len(problems)} problems")
        return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
