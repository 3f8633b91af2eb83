"""What a change of the run manifest means for the loop, as pure functions of manifests (tested
with manifests written in the tests): the events to log, and which episodes call for a retrain.

An episode calls for a retrain once it ended (not discarded, not unfinished) with at least one
intervention and the recorder acknowledged it as saved, so its file is whole on disk (thesis
Algorithm 1: update the policy at the end of every episode in which the human took over).
Episodes are keyed by their file, which is unique in a run even when an id repeats (a restarted
arbiter).
"""

from dataclasses import dataclass


def key(episode: dict) -> str:
    return episode.get("file") or f"episode {episode.get('id')}"


def wants_retrain(episode: dict) -> bool:
    return episode.get("end") == "ended" and bool(episode.get("saved")) and int(episode.get("interventions") or 0) > 0


@dataclass(frozen=True)
class Decision:
    # Episodes newly ready for a retrain, in manifest order: (key, id).
    retrain_for: tuple
    complete: bool


def decide(manifest: dict, handled) -> Decision:
    """The episodes of ``manifest`` that call for a retrain and are not in ``handled`` (keys)."""
    ready = tuple((key(e), e.get("id")) for e in manifest.get("episodes", []) if wants_retrain(e) and key(e) not in handled)
    return Decision(retrain_for=ready, complete=bool(manifest.get("complete")))


def events(before, after: dict) -> list:
    """One line per thing that happened between two manifests (``before`` None: the first read)."""
    old = {key(e): e for e in (before or {}).get("episodes", [])}
    lines = []
    for episode in after.get("episodes", []):
        was = old.get(key(episode), {})
        eid, kind = episode.get("id"), episode.get("kind", "?")
        if not was:
            lines.append(f"episode {eid} ({kind}) started")
        if episode.get("end") != was.get("end") and episode.get("end") in ("ended", "discarded"):
            lines.append(
                f"episode {eid} {episode['end']}: {episode.get('outcome') or 'no outcome'}, "
                f"{episode.get('interventions', 0)} intervention(s), {episode.get('human_samples', 0)} human samples"
            )
        if episode.get("saved") and not was.get("saved"):
            lines.append(f"episode {eid} saved")
    if after.get("complete") and not (before or {}).get("complete"):
        lines.append("the run is complete (the recorder stopped)")
    return lines
