use std::collections::{BTreeMap, BTreeSet};

use proptest::prelude::*;

use super::*;

fn report(
    op: &str,
    t_ns: u64,
    idle: bool,
    sent: &[(&str, u64)],
    received: &[(&str, u64)],
) -> StepReport {
    let map = |pairs: &[(&str, u64)]| pairs.iter().map(|(k, n)| ((*k).to_owned(), *n)).collect();
    StepReport {
        operator: op.into(),
        t_ns,
        idle,
        sent: map(sent),
        received: map(received),
        unsubscribed: Vec::new(),
    }
}

fn ops(names: &[&str]) -> BTreeSet<String> {
    names.iter().map(|n| (*n).to_owned()).collect()
}

#[test]
fn two_equal_balanced_waves_of_idle_operators_are_rest() {
    let mut waves = Waves::default();
    let expected = ops(&["sim", "policy"]);
    let wave = || {
        vec![
            report("sim", 20, true, &[("f", 1)], &[("a", 1)]),
            report("policy", 20, true, &[("a", 1)], &[("f", 1)]),
        ]
    };
    assert_eq!(waves.observe(20, &expected, wave()), Verdict::Changing);
    assert_eq!(waves.observe(20, &expected, wave()), Verdict::Rest);
}

#[test]
fn a_message_on_the_way_is_not_rest() {
    let mut waves = Waves::default();
    let expected = ops(&["sim", "policy"]);
    let wave = || {
        vec![
            report("sim", 20, true, &[("f", 2)], &[]),
            report("policy", 20, true, &[], &[("f", 1)]),
        ]
    };
    waves.observe(20, &expected, wave());
    assert_eq!(
        waves.observe(20, &expected, wave()),
        Verdict::Unbalanced(BTreeMap::from([("f".to_owned(), -1)]))
    );
}

#[test]
fn a_busy_a_behind_or_a_silent_operator_holds_the_step() {
    let mut waves = Waves::default();
    let expected = ops(&["sim", "policy", "task"]);
    let wave = vec![
        report("sim", 20, true, &[], &[]),
        report("policy", 0, true, &[], &[]),
    ];
    assert_eq!(
        waves.observe(20, &expected, wave.clone()),
        Verdict::Missing(vec!["task".into()])
    );
    let mut wave = wave;
    wave.push(report("task", 20, false, &[], &[]));
    assert_eq!(
        waves.observe(20, &expected, wave),
        Verdict::Busy(vec!["policy".into(), "task".into()])
    );
}

#[test]
fn what_is_written_off_balances_from_then_on() {
    let mut waves = Waves::default();
    let expected = ops(&["sim", "rec"]);
    let wave = |received| {
        vec![
            report("sim", 20, true, &[("s", 3)], &[]),
            report("rec", 20, true, &[], &[("s", received)]),
        ]
    };
    waves.observe(20, &expected, wave(5));
    let Verdict::Unbalanced(extra) = waves.observe(20, &expected, wave(5)) else {
        panic!("expected an imbalance");
    };
    waves.absorb(&extra);
    waves.begin();
    waves.observe(20, &expected, wave(5));
    assert_eq!(waves.observe(20, &expected, wave(5)), Verdict::Rest);
}

/// A flow of four operators passing messages down a chain (a → b → c → d), each sending none
/// to two messages on for each it handles, every answer taken at
/// some moment of a random run: whenever a wave says rest, no message is on the way and every
/// operator has handled what it was given. As in a flow at step t, the first operator starts
/// with timers due (`jobs`), each of which sends one message when handled; nothing else sends
/// unprompted (the four-counter method holds for operators that act only on what they are given:
/// an idle operator sends nothing until something arrives).
#[derive(Debug, Clone)]
enum Move {
    /// A message on the way to operator `0` arrives (is counted received).
    Deliver(usize),
    /// Operator `0` handles one arrival (or, the first, one timer) and sends `1` messages on
    /// for it, none to two (the last one keeps it).
    Handle(usize, u64),
    /// Operator `0` answers the wave in progress.
    Answer(usize),
}

fn moves() -> impl Strategy<Value = (u64, Vec<Move>)> {
    (
        0..6u64,
        prop::collection::vec(
            prop_oneof![
                (1..4usize).prop_map(Move::Deliver),
                (0..4usize, 0..3u64).prop_map(|(i, k)| Move::Handle(i, k)),
                (0..4usize).prop_map(Move::Answer),
            ],
            0..400,
        ),
    )
}

proptest! {
    #[test]
    fn rest_is_never_declared_while_a_message_is_on_the_way_or_unhandled((jobs, moves) in moves()) {
        let names = ["a", "b", "c", "d"];
        let expected = ops(&names);
        let key = |j: usize| format!("k{j}");
        let (mut wire, mut inbox) = ([0u64; 4], [jobs, 0, 0, 0]);
        let (mut sent, mut received) = ([0u64; 4], [0u64; 4]);
        let mut answers: Vec<StepReport> = Vec::new();
        let mut waves = Waves::default();
        for m in moves {
            match m {
                Move::Deliver(i) if wire[i] > 0 => {
                    wire[i] -= 1;
                    inbox[i] += 1;
                    received[i] += 1;
                }
                Move::Handle(i, k) if inbox[i] > 0 => {
                    inbox[i] -= 1;
                    if i + 1 < 4 {
                        sent[i] += k;
                        wire[i + 1] += k;
                    }
                }
                Move::Deliver(_) | Move::Handle(..) => {}
                Move::Answer(i) => {
                    if answers.iter().any(|r| r.operator == names[i]) {
                        continue;
                    }
                    answers.push(StepReport {
                        operator: names[i].into(),
                        t_ns: 1,
                        idle: inbox[i] == 0,
                        sent: (sent[i] > 0).then(|| (key(i + 1), sent[i])).into_iter().collect(),
                        received: (received[i] > 0).then(|| (key(i), received[i])).into_iter().collect(),
                        unsubscribed: Vec::new(),
                    });
                    if answers.len() == 4 {
                        let verdict = waves.observe(1, &expected, std::mem::take(&mut answers));
                        if verdict == Verdict::Rest {
                            prop_assert_eq!((wire, inbox), ([0; 4], [0; 4]));
                        }
                    }
                }
            }
        }
    }
}
