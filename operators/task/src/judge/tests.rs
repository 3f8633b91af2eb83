use hitl_schemas::Header;

use super::*;

const S: u64 = 1_000_000_000;

fn rules() -> Rules {
    Rules {
        success_area: 0.08,
        timeout_ns: 30 * S,
        lost_ns: 2 * S,
    }
}

fn header(stamp_ns: u64) -> Header {
    Header {
        seq: 0,
        stamp_ns,
        ..Default::default()
    }
}

fn state(episode_id: u64, collided: bool, t: u64) -> VehicleState {
    VehicleState {
        header: header(t),
        episode_id,
        collided,
        ..VehicleState::default()
    }
}

fn features(area: Option<f32>, t: u64) -> Features {
    Features {
        header: header(t),
        values: vec![0.5; 8]
            .into_iter()
            .chain([area.unwrap_or(0.0)])
            .collect(),
        names: vec![],
        valid: area.is_some(),
        source_seq: 0,
        chain: Default::default(),
    }
}

/// Received when stamped: the sender's clock and ours agree.
fn on_state(judge: &mut Judge, state: &VehicleState) -> Option<Verdict> {
    judge.on_state(state, state.header.stamp_ns).unwrap()
}

fn on_features(judge: &mut Judge, features: &Features) -> Option<Verdict> {
    judge
        .on_features(features, features.header.stamp_ns)
        .unwrap()
}

fn started(t: u64) -> Judge {
    let mut judge = Judge::new(rules());
    judge.on_started(1, t);
    assert_eq!(on_state(&mut judge, &state(1, false, t + 10)), None);
    assert_eq!(judge.running(), Some((1, t + 10)));
    judge
}

fn outcome(verdict: Option<Verdict>) -> Option<TaskOutcome> {
    verdict.map(|v| v.outcome)
}

#[test]
fn success_when_the_tag_is_big_enough() {
    let mut judge = started(100);
    assert_eq!(on_features(&mut judge, &features(Some(0.02), 200)), None);
    assert_eq!(
        outcome(on_features(&mut judge, &features(Some(0.09), 300))),
        Some(TaskOutcome::Success)
    );
    assert_eq!(
        judge.running(),
        None,
        "judged once, then idle until the next start"
    );
}

#[test]
fn frames_from_before_the_reset_are_ignored() {
    let mut judge = started(100);
    assert_eq!(on_features(&mut judge, &features(Some(0.5), 50)), None);
    assert!(judge.running().is_some());
}

#[test]
fn the_old_episode_state_does_not_start_the_new_one() {
    let mut judge = Judge::new(rules());
    judge.on_started(4, 5);
    assert_eq!(on_state(&mut judge, &state(3, false, 5)), None);
    assert_eq!(judge.running(), None);
    judge.on_started(4, 6); // the arbiter repeats the start: nothing changes
    assert_eq!(on_state(&mut judge, &state(4, false, 6)), None);
    assert_eq!(judge.running(), Some((4, 6)));
}

#[test]
fn a_state_stamped_well_before_the_start_does_not_confirm_it() {
    let mut judge = Judge::new(rules());
    judge.on_started(1, 100 * S);
    // The right id, but from before the arbiter asked (a replay, or a clock far behind): it
    // would time the episode out at once.
    assert_eq!(judge.on_state(&state(1, false, 0), 100 * S), Ok(None));
    assert_eq!(judge.running(), None);
    // Within the slack of the start: a clock a little behind ours.
    let t = 100 * S - STAMP_SLACK_NS;
    assert_eq!(judge.on_state(&state(1, false, t), 100 * S), Ok(None));
    assert_eq!(judge.running(), Some((1, t)));
}

#[test]
fn stamps_from_the_future_are_refused_and_change_nothing() {
    let mut judge = started(0);
    let before = judge.clone();
    let now = 5 * S;
    let refused = judge.on_features(&features(Some(0.5), u64::MAX), now);
    assert_eq!(
        refused,
        Err(Absurd::FromTheFuture {
            stamp_ns: u64::MAX,
            received_ns: now
        })
    );
    assert!(refused.unwrap_err().to_string().contains("ahead"));
    let refused = judge.on_state(&state(1, true, now + STAMP_SLACK_NS + 1), now);
    assert!(refused.is_err());
    assert_eq!(judge, before);
    // Up to the slack ahead is a clock a little fast, not garbage.
    let verdict = judge.on_state(&state(1, true, now + STAMP_SLACK_NS), now);
    assert_eq!(outcome(verdict.unwrap()), Some(TaskOutcome::Collision));
}

#[test]
fn a_state_from_the_future_cannot_start_an_episode_that_never_times_out() {
    let mut judge = Judge::new(rules());
    judge.on_started(1, S);
    assert!(judge.on_state(&state(1, false, u64::MAX), S).is_err());
    assert_eq!(on_state(&mut judge, &state(1, false, 2 * S)), None);
    assert_eq!(outcome(judge.on_time(40 * S)), Some(TaskOutcome::Timeout));
}

#[test]
fn an_area_that_is_no_fraction_is_refused() {
    let mut judge = started(0);
    let before = judge.clone();
    for bad in [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1.5,
        -0.1,
        f32::MAX,
    ] {
        let refused = judge.on_features(&features(Some(bad), S), S);
        let same = matches!(refused, Err(Absurd::Area(a)) if a.to_bits() == bad.to_bits());
        assert!(same, "{bad}: {refused:?}");
    }
    let none = Features {
        values: vec![],
        ..features(Some(0.5), S)
    };
    let refused = judge.on_features(&none, S).unwrap_err();
    assert_eq!(refused, Absurd::NoArea { index: 8, len: 0 });
    assert_eq!(
        refused.to_string(),
        "valid, but no area at values[8] (0 values)"
    );
    assert_eq!(judge, before, "refused, so nothing changed");
    // Not valid: the area is not read, whatever the values.
    let empty = Features {
        values: vec![],
        ..features(None, S)
    };
    assert_eq!(judge.on_features(&empty, S), Ok(None));
    // A subnormal area is a fraction, just a tiny one.
    let tiny = f32::from_bits(1);
    assert_eq!(on_features(&mut judge, &features(Some(tiny), S)), None);
}

#[test]
fn the_area_is_found_by_name_or_position_in_a_million_values() {
    let mut values = vec![f32::NAN; 1_000_000];
    values[999_999] = 0.5;
    let mut names = vec![String::new(); 1_000_000];
    names[999_999] = "area".into();
    let big = Features {
        values,
        names,
        ..features(Some(0.0), S)
    };
    assert_eq!(area_of(&big), Ok(0.5));
    let mut judge = started(0);
    let verdict = judge.on_features(&big, S).unwrap();
    assert_eq!(outcome(verdict), Some(TaskOutcome::Success));
    // Named beyond the values: no area.
    let mismatched = Features {
        names: vec!["x".into(), "area".into()],
        values: vec![0.5],
        ..features(Some(0.0), S)
    };
    assert_eq!(
        area_of(&mismatched),
        Err(Absurd::NoArea { index: 1, len: 1 })
    );
}

#[test]
fn an_episode_the_arbiter_ended_is_reported_as_it_ended_and_not_judged_again() {
    let mut judge = started(0);
    let verdict = judge.on_ended(1, TaskOutcome::Aborted, S).unwrap();
    assert_eq!((verdict.id, verdict.outcome), (1, TaskOutcome::Aborted));
    assert_eq!(judge.on_time(60 * S), None);
    assert_eq!(on_features(&mut judge, &features(Some(0.5), S)), None);
    assert_eq!(judge.on_ended(1, TaskOutcome::Aborted, 2 * S), None, "once");
}

#[test]
fn episode_events_start_and_end() {
    let event = |kind, outcome| EpisodeEvent {
        episode_id: 3,
        kind,
        outcome,
        ..EpisodeEvent::default()
    };
    let mut judge = Judge::new(rules());
    assert_eq!(
        judge.on_episode(&event(EpisodeEventKind::Started, TaskOutcome::Running), S),
        None
    );
    assert_eq!(
        judge.on_episode(&event(EpisodeEventKind::Saved, TaskOutcome::Success), S),
        None
    );
    let verdict = judge.on_episode(
        &event(EpisodeEventKind::Discarded, TaskOutcome::Running),
        2 * S,
    );
    let verdict = verdict.unwrap();
    assert_eq!((verdict.id, verdict.outcome), (3, TaskOutcome::Aborted));
    assert_eq!(
        verdict.elapsed_s, 0.0,
        "never confirmed: it ran for no time"
    );
}

#[test]
fn failures() {
    let mut judge = started(0);
    assert_eq!(
        outcome(on_state(&mut judge, &state(1, true, S))),
        Some(TaskOutcome::Collision)
    );

    let mut judge = started(0);
    assert_eq!(on_features(&mut judge, &features(None, S)), None);
    assert_eq!(
        outcome(on_features(&mut judge, &features(None, 3 * S))),
        Some(TaskOutcome::TargetLost)
    );

    let mut judge = started(0);
    on_features(&mut judge, &features(Some(0.01), S));
    assert_eq!(outcome(judge.on_time(31 * S)), Some(TaskOutcome::Timeout));
}

mod random;
