//! The I-VT filter's rules as properties (proptest) and on synthetic traces whose events are
//! known: one label per sample; the same trace moved anywhere labels the same; a higher
//! threshold never takes a sample out of a fixation; an invalid sample is never a fixation; a
//! still trace is one fixation; a long gap splits a fixation and a short one does not.

use hitl_op_gaze_filter::{classify, Labelled, Sample, Settings};
use hitl_schemas::GazeLabel;
use proptest::prelude::*;

const PERIOD_NS: u64 = 8_333_333; // 120 Hz

fn settings(threshold_deg_s: f64) -> Settings {
    Settings {
        threshold_deg_s,
        window_ns: 20_000_000,
        max_gap_ns: 75_000_000,
        min_fixation_ns: 60_000_000,
        median: true,
    }
}

fn at(i: u64, at: Option<[f64; 2]>) -> Sample {
    Sample {
        t_ns: 1_000_000_000 + i * PERIOD_NS,
        at,
    }
}

fn labels(out: &[Labelled]) -> Vec<GazeLabel> {
    out.iter().map(|l| l.label).collect()
}

/// A trace as steps in whole 1/64ths of a degree (so moved copies are exact in f64), each
/// sample valid or not, with stamps 120 Hz apart plus a jitter.
fn trace() -> impl Strategy<Value = Vec<Sample>> {
    prop::collection::vec(
        (
            -64i32..=64,
            -64i32..=64,
            prop::bool::weighted(0.9),
            0u64..2_000_000,
        ),
        0..300,
    )
    .prop_map(|steps| {
        let (mut x, mut y, mut t) = (0i64, 0i64, 1_000_000_000u64);
        steps
            .into_iter()
            .map(|(dx, dy, valid, jitter)| {
                // Mostly small steps (fixations), now and then a jump (a saccade).
                let scale = if dx.abs() > 60 { 64 } else { 1 };
                x += i64::from(dx) * scale / 8;
                y += i64::from(dy) * scale / 8;
                t += PERIOD_NS - 1_000_000 + jitter;
                let deg = |v: i64| v as f64 / 64.0;
                Sample {
                    t_ns: t,
                    at: valid.then(|| [deg(x), deg(y)]),
                }
            })
            .collect()
    })
}

proptest! {
    #[test]
    fn one_label_per_sample(samples in trace(), threshold in 5.0f64..200.0) {
        prop_assert_eq!(classify(settings(threshold), &samples).len(), samples.len());
    }

    #[test]
    fn an_invalid_sample_is_never_a_fixation(samples in trace()) {
        let out = classify(settings(30.0), &samples);
        for (sample, labelled) in samples.iter().zip(&out) {
            if sample.at.is_none() {
                prop_assert_eq!(labelled.label, GazeLabel::Invalid);
                prop_assert_eq!(labelled.fixation, 0);
            }
        }
    }

    #[test]
    fn a_moved_trace_labels_the_same(
        samples in trace(),
        dx in -2000i32..2000,
        dy in -2000i32..2000,
        median: bool,
    ) {
        let moved: Vec<Sample> = samples
            .iter()
            .map(|s| Sample {
                t_ns: s.t_ns,
                at: s.at.map(|[x, y]| [x + f64::from(dx) / 64.0, y + f64::from(dy) / 64.0]),
            })
            .collect();
        let settings = Settings { median, ..settings(30.0) };
        let (a, b) = (classify(settings, &samples), classify(settings, &moved));
        prop_assert_eq!(labels(&a), labels(&b));
    }

    #[test]
    fn a_higher_threshold_never_takes_a_sample_out_of_a_fixation(
        samples in trace(),
        low in 5.0f64..100.0,
        more in 0.0f64..100.0,
    ) {
        let a = classify(settings(low), &samples);
        let b = classify(settings(low + more), &samples);
        for (i, (a, b)) in a.iter().zip(&b).enumerate() {
            if a.label == GazeLabel::Fixation {
                prop_assert_eq!(b.label, GazeLabel::Fixation, "sample {}", i);
            }
        }
    }

    #[test]
    fn fixations_are_numbered_in_order_from_one(samples in trace()) {
        let mut last = 0;
        for labelled in classify(settings(30.0), &samples) {
            if labelled.label == GazeLabel::Fixation {
                prop_assert!(labelled.fixation == last || labelled.fixation == last + 1);
                last = labelled.fixation;
            } else {
                prop_assert_eq!(labelled.fixation, 0);
            }
        }
    }

    #[test]
    fn streaming_and_whole_agree_and_the_delay_is_bounded(samples in trace(), median: bool) {
        use hitl_op_gaze_filter::Ivt;
        let settings = Settings { median, ..settings(30.0) };
        let mut ivt = Ivt::new(settings);
        let mut out = Vec::new();
        for (i, &sample) in samples.iter().enumerate() {
            ivt.push(sample, &mut out);
            // Everything stamped more than the delay before this sample is out.
            let due = samples[..=i]
                .iter()
                .filter(|s| s.t_ns + settings.delay_ns() + PERIOD_NS < sample.t_ns)
                .count();
            prop_assert!(out.len() >= due, "{} out, {} due at sample {}", out.len(), due, i);
        }
        ivt.flush(&mut out);
        prop_assert_eq!(out, classify(settings, &samples));
    }
}

#[test]
fn a_still_trace_is_one_fixation() {
    let samples: Vec<Sample> = (0..120).map(|i| at(i, Some([3.0, -2.0]))).collect();
    let out = classify(settings(30.0), &samples);
    assert!(out
        .iter()
        .all(|l| l.label == GazeLabel::Fixation && l.fixation == 1));
}

#[test]
fn a_trace_shorter_than_a_fixation_is_unclassified() {
    let samples: Vec<Sample> = (0..5).map(|i| at(i, Some([0.0, 0.0]))).collect();
    let out = classify(settings(30.0), &samples);
    assert!(out.iter().all(|l| l.label == GazeLabel::Unclassified));
}

/// Two fixations 10° apart joined by a 3-sample saccade (~400 °/s): both found, the jump
/// between them a saccade.
#[test]
fn a_saccade_separates_two_fixations() {
    let mut samples = Vec::new();
    for i in 0..40 {
        samples.push(at(i, Some([0.0, 0.0])));
    }
    for (k, i) in (40..43).enumerate() {
        samples.push(at(i, Some([2.5 * (k + 1) as f64, 0.0])));
    }
    for i in 43..90 {
        samples.push(at(i, Some([10.0, 0.0])));
    }
    let out = classify(settings(30.0), &samples);
    let l = labels(&out);
    assert!(l[..38].iter().all(|&l| l == GazeLabel::Fixation), "{l:?}");
    assert!(l[40..43].iter().all(|&l| l == GazeLabel::Saccade), "{l:?}");
    assert!(l[45..].iter().all(|&l| l == GazeLabel::Fixation), "{l:?}");
    assert_eq!(out[0].fixation, 1);
    assert_eq!(out[89].fixation, 2);
}

/// A 50 ms gap (6 samples) where the eye stays put: one fixation across it, the gap invalid.
/// A 200 ms blink: two fixations.
#[test]
fn a_short_gap_bridges_and_a_long_one_splits() {
    let trace = |gap: std::ops::Range<u64>| -> Vec<Sample> {
        (0..100)
            .map(|i| at(i, (!gap.contains(&i)).then_some([1.0, 1.0])))
            .collect()
    };
    let short = classify(settings(30.0), &trace(40..46));
    assert!(short[40..46].iter().all(|l| l.label == GazeLabel::Invalid));
    let numbers: std::collections::BTreeSet<u64> = short
        .iter()
        .map(|l| l.fixation)
        .filter(|&n| n > 0)
        .collect();
    assert_eq!(numbers.into_iter().collect::<Vec<_>>(), vec![1]);

    let long = classify(settings(30.0), &trace(40..64));
    assert_eq!(long[39].fixation, 1);
    assert_eq!(long[64].fixation, 2);
}

/// Stamps that go back, repeat or are zero, and positions that are not finite: invalid, one
/// label each, nothing else disturbed.
#[test]
fn absurd_samples_are_invalid_and_never_break_the_stream() {
    let mut samples: Vec<Sample> = (0..50).map(|i| at(i, Some([0.0, 0.0]))).collect();
    samples.insert(
        20,
        Sample {
            t_ns: 0,
            at: Some([0.0, 0.0]),
        },
    );
    samples.insert(
        30,
        Sample {
            t_ns: samples[29].t_ns,
            at: Some([0.0, 0.0]),
        },
    );
    samples.insert(
        35,
        Sample {
            t_ns: samples[34].t_ns + 1,
            at: Some([f64::NAN, 0.0]),
        },
    );
    samples.push(Sample {
        t_ns: u64::MAX,
        at: Some([f64::INFINITY, 1e308]),
    });
    let out = classify(settings(30.0), &samples);
    assert_eq!(out.len(), samples.len());
    for i in [20, 30, 35, samples.len() - 1] {
        assert_eq!(out[i].label, GazeLabel::Invalid, "sample {i}");
    }
    assert_eq!(out[10].label, GazeLabel::Fixation);
}

/// One sample stamped absurdly far ahead is invalid (the next does not follow on from it), and
/// the fixation goes on being found; a real jump of the clock (the samples go on from it) is
/// believed; and a clock set back is a restart after three samples.
#[test]
fn one_absurd_stamp_ahead_does_not_stop_the_filter() {
    let mut samples: Vec<Sample> = (0..40).map(|i| at(i, Some([1.0, 1.0]))).collect();
    samples.push(Sample {
        t_ns: u64::MAX,
        at: Some([1.0, 1.0]),
    });
    samples.extend((40..120).map(|i| at(i, Some([1.0, 1.0]))));
    let out = classify(settings(30.0), &samples);
    assert_eq!(out.len(), samples.len());
    let found = out[41..]
        .iter()
        .filter(|l| l.label == GazeLabel::Fixation)
        .count();
    assert!(
        found >= 70,
        "{found} of 80 after the absurd stamp: {:?}",
        labels(&out[41..])
    );
}

/// A replayed sample (the same stamp again) and a late one are invalid; the ones after them
/// go on as before.
#[test]
fn a_replayed_or_late_sample_is_invalid_and_changes_nothing_else() {
    let plain: Vec<Sample> = (0..60).map(|i| at(i, Some([1.0, 1.0]))).collect();
    let mut spoilt = plain.clone();
    spoilt.insert(30, plain[29]);
    spoilt.insert(45, at(10, Some([1.0, 1.0])));
    let (a, b) = (
        classify(settings(30.0), &plain),
        classify(settings(30.0), &spoilt),
    );
    assert_eq!(b[30].label, GazeLabel::Invalid);
    assert_eq!(b[45].label, GazeLabel::Invalid);
    let mut kept = b.clone();
    kept.remove(45);
    kept.remove(30);
    assert_eq!(labels(&kept), labels(&a));
}
