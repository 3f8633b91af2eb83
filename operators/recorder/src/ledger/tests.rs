#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use std::collections::BTreeMap;

use hitl_schemas::{EpisodeKind, Header, TaskOutcome};
use proptest::prelude::*;

use super::*;

fn event(id: u64, kind: EpisodeEventKind, stamp_ns: u64) -> Fact {
    Fact::Episode(EpisodeEvent {
        header: Header {
            seq: 0,
            stamp_ns,
            ..Default::default()
        },
        episode_id: id,
        kind,
        outcome: if kind == EpisodeEventKind::Ended {
            TaskOutcome::Success
        } else {
            TaskOutcome::Running
        },
        episode_kind: EpisodeKind::Rollout,
        ..EpisodeEvent::default()
    })
}

fn tick(id: u64, human: bool) -> Fact {
    Fact::Tick {
        episode_id: id,
        human,
    }
}

/// The file each step list writes to.
fn written_to(steps: &[Step]) -> Vec<&str> {
    steps
        .iter()
        .filter_map(|s| match s {
            Step::Write { file } => Some(file.as_str()),
            _ => None,
        })
        .collect()
}

#[test]
fn an_episode_gets_its_own_file_from_start_to_end() {
    let (mut ledger, first) = Ledger::new("f", "run", "rec", 0);
    assert_eq!(
        first[0],
        Step::Open {
            file: "between-0000.mcap".into(),
            role: FileRole::Between,
            episode_id: None
        }
    );
    let mut seq = 0..;
    let mut feed = |ledger: &mut Ledger, input: &str, fact: Fact| {
        ledger.message(input, seq.next().unwrap(), 0, &fact)
    };
    assert_eq!(
        written_to(&feed(&mut ledger, "t", tick(0, false))),
        ["between-0000.mcap"]
    );
    let started = feed(
        &mut ledger,
        "e",
        event(7, EpisodeEventKind::Started, 1_000_000_000),
    );
    assert_eq!(
        started[..2],
        [
            Step::Close {
                file: "between-0000.mcap".into(),
                ack: None
            },
            Step::Open {
                file: "episode-000007.mcap".into(),
                role: FileRole::Episode,
                episode_id: Some(7)
            }
        ]
    );
    assert_eq!(written_to(&started), ["episode-000007.mcap"]);
    feed(&mut ledger, "t", tick(7, true));
    feed(&mut ledger, "t", tick(7, false));
    feed(&mut ledger, "t", tick(3, true)); // another episode's tick: not this one's sample
    feed(
        &mut ledger,
        "e",
        event(7, EpisodeEventKind::InterventionStarted, 0),
    );
    feed(
        &mut ledger,
        "a",
        Fact::Action {
            model_id: "abc".into(),
        },
    );
    let ended = feed(
        &mut ledger,
        "e",
        event(7, EpisodeEventKind::Ended, 3_500_000_000),
    );
    assert_eq!(written_to(&ended), ["episode-000007.mcap"]);
    assert!(ended.contains(&Step::Close {
        file: "episode-000007.mcap".into(),
        ack: Some(7)
    }));
    assert_eq!(
        written_to(&feed(&mut ledger, "t", tick(0, false))),
        ["between-0001.mcap"]
    );

    let episode = &ledger.manifest().episodes[0];
    assert_eq!(
        (episode.end, episode.outcome),
        (EpisodeEnd::Ended, TaskOutcome::Success)
    );
    assert_eq!(
        (episode.ticks, episode.human_samples, episode.interventions),
        (2, 1, 1)
    );
    assert_eq!(episode.duration_s, 2.5);
    assert_eq!(episode.models.iter().collect::<Vec<_>>(), ["abc"]);
    assert!(!episode.saved);
    let written = BTreeMap::from([("t".to_owned(), 4)]);
    let saved = ledger.closed("episode-000007.mcap", written, None).unwrap();
    assert!(saved.saved);
    assert_eq!(ledger.manifest().files[1].queued["t"], 3);
}

#[test]
fn a_failed_file_is_not_acknowledged_and_a_repeated_id_gets_a_new_name() {
    let (mut ledger, _) = Ledger::new("f", "run", "rec", 0);
    for (seq, kind) in [
        EpisodeEventKind::Started,
        EpisodeEventKind::Discarded,
        EpisodeEventKind::Started,
    ]
    .into_iter()
    .enumerate()
    {
        ledger.message("e", seq as u64, 0, &event(1, kind, 0));
    }
    let names: Vec<&str> = ledger
        .manifest()
        .files
        .iter()
        .map(|f| f.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "between-0000.mcap",
            "episode-000001.mcap",
            "between-0001.mcap",
            "episode-000001-2.mcap"
        ]
    );
    let error = Some("disk full".to_owned());
    assert!(ledger
        .closed("episode-000001.mcap", BTreeMap::new(), error)
        .is_none());
    assert_eq!(ledger.manifest().episodes[0].end, EpisodeEnd::Discarded);
    let finish = ledger.finish(0);
    assert_eq!(
        finish[0],
        Step::Close {
            file: "episode-000001-2.mcap".into(),
            ack: None
        }
    );
    assert_eq!(ledger.manifest().episodes[1].end, EpisodeEnd::Unfinished);
}

fn any_fact() -> impl Strategy<Value = Fact> {
    let kinds = prop::sample::select(vec![
        EpisodeEventKind::Started,
        EpisodeEventKind::Ended,
        EpisodeEventKind::Discarded,
        EpisodeEventKind::InterventionStarted,
        EpisodeEventKind::InterventionEnded,
        EpisodeEventKind::Saved,
    ]);
    prop_oneof![
        (0..4u64, kinds, any::<u64>()).prop_map(|(id, kind, stamp)| event(id, kind, stamp)),
        (0..4u64, any::<bool>()).prop_map(|(id, human)| tick(id, human)),
        "[a-c]{0,2}".prop_map(|model_id| Fact::Action { model_id }),
        Just(Fact::Nothing),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    /// Any order of any events: every message goes to exactly one open file, files open and
    /// close in turn, and the counts add up.
    #[test]
    fn every_message_lands_in_exactly_one_open_file(
        facts in prop::collection::vec((0..3usize, any::<u64>(), any::<u64>(), any_fact()), 0..120),
        dropped in prop::collection::vec(any::<bool>(), 120),
    ) {
        let inputs = ["a", "b", "c"];
        let (mut ledger, steps) = Ledger::new("f", "run", "rec", 0);
        let mut open: Vec<String> = Vec::new();
        let apply = |steps: &[Step], open: &mut Vec<String>| -> Result<Vec<String>, TestCaseError> {
            let mut writes = Vec::new();
            for step in steps {
                match step {
                    Step::Open { file, .. } => {
                        prop_assert!(open.is_empty(), "{file} opened while {open:?} is open");
                        open.push(file.clone());
                    }
                    Step::Close { file, .. } => {
                        let closed = open.pop();
                        prop_assert_eq!(closed.as_ref(), Some(file));
                    }
                    Step::Write { file } => {
                        prop_assert_eq!(open.last(), Some(file));
                        writes.push(file.clone());
                    }
                    Step::Manifest => {}
                }
            }
            Ok(writes)
        };
        apply(&steps, &mut open)?;
        let mut kept = 0u64;
        for (i, (input, seq, received, fact)) in facts.iter().enumerate() {
            let steps = ledger.message(inputs[*input], *seq, *received, fact);
            let writes = apply(&steps, &mut open)?;
            prop_assert_eq!(writes.len(), 1);
            if dropped[i] {
                ledger.dropped(inputs[*input], &writes[0]);
            } else {
                kept += 1;
            }
        }
        apply(&ledger.finish(0), &mut open)?;
        prop_assert!(open.is_empty());
        let manifest = ledger.manifest();
        let queued: u64 = manifest.files.iter().flat_map(|f| f.queued.values()).sum();
        let dropped: u64 = manifest.inputs.values().map(|i| i.dropped).sum();
        let received: u64 = manifest.inputs.values().map(|i| i.seqs.received).sum();
        prop_assert_eq!(queued, kept);
        prop_assert_eq!(received, facts.len() as u64);
        prop_assert_eq!(queued + dropped, received);
        for episode in &manifest.episodes {
            prop_assert!(episode.human_samples <= episode.ticks);
            prop_assert!(episode.duration_s >= 0.0);
            prop_assert!(manifest.files.iter().any(|f| f.name == episode.file));
        }
        prop_assert!(manifest.complete);
    }
}
