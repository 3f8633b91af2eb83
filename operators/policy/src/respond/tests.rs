use std::cell::Cell;

use proptest::prelude::*;

use super::*;

const THESIS: Answering = Answering {
    input_len: 8,
    output_len: 3,
    unit_speed: Some(0.5),
};

fn features(valid: bool, values: Vec<f32>) -> Features {
    Features {
        values,
        valid,
        ..Features::default()
    }
}

fn answers(action: Vec<f32>) -> impl FnOnce(&[f32]) -> Result<Vec<f32>, ModelError> {
    move |_| Ok(action)
}

#[test]
fn a_tag_in_view_is_answered_through_the_post_processing() {
    let mut seen = Vec::new();
    let action = respond(&features(true, vec![0.1; 9]), THESIS, |input| {
        seen = input.to_vec();
        Ok(vec![3.0, 0.0, 4.0])
    })
    .unwrap();
    assert_eq!(
        seen,
        vec![0.1; 8],
        "the first input_len values, not the area after them"
    );
    assert!((action[0] - 0.3).abs() < 1e-6 && (action[2] - 0.4).abs() < 1e-6);
}

#[test]
fn no_tag_holds_still_without_asking_the_model() {
    let action = respond(&features(false, vec![]), THESIS, |_| unreachable!()).unwrap();
    assert_eq!(action, vec![0.0; 3]);
    let action = respond(
        &features(false, vec![f32::NAN; 8]),
        THESIS,
        |_| unreachable!(),
    );
    assert_eq!(
        action.unwrap(),
        vec![0.0; 3],
        "values of an invalid vector are not read"
    );
}

#[test]
fn what_the_contract_cannot_feed_is_not_answered() {
    let refused = |values: Vec<f32>| {
        respond(&features(true, values), THESIS, |_| unreachable!())
            .unwrap_err()
            .to_string()
    };
    assert_eq!(refused(vec![]), "0 values; the model needs 8");
    assert_eq!(refused(vec![0.5; 7]), "7 values; the model needs 8");
    let mut nan = vec![0.5; 1_000_000];
    nan[3] = f32::NAN;
    assert_eq!(refused(nan), "values[3] is NaN");
    let mut inf = vec![0.5; 8];
    inf[7] = f32::NEG_INFINITY;
    assert_eq!(refused(inf), "values[7] is -inf");
    // A million values: the model reads its 8, whatever follows them.
    let mut big = vec![f32::NAN; 1_000_000];
    big[..8].fill(0.25);
    assert!(respond(&features(true, big), THESIS, answers(vec![1.0, 0.0, 0.0])).is_ok());
}

#[test]
fn a_nan_action_is_never_sent() {
    for speed in [Some(0.5), None] {
        let answering = Answering {
            unit_speed: speed,
            ..THESIS
        };
        let f = features(true, vec![0.5; 8]);
        let error = respond(&f, answering, answers(vec![0.1, f32::NAN, 0.2])).unwrap_err();
        assert_eq!(error.to_string(), "the model answered NaN at action[1]");
        let error = respond(&f, answering, answers(vec![f32::INFINITY, 0.0, 0.0])).unwrap_err();
        assert!(matches!(
            error,
            Unanswered::OutputNotFinite { index: 0, .. }
        ));
        let error = respond(&f, answering, answers(vec![0.1; 4])).unwrap_err();
        assert_eq!(
            error.to_string(),
            "the model answered 4 values; the contract wants 3"
        );
        let failed = |_: &[f32]| Err(ModelError::OutputLen { got: 0, want: 3 });
        assert!(matches!(
            respond(&f, answering, failed),
            Err(Unanswered::Model(_))
        ));
    }
}

/// Mostly ordinary, often garbage: NaN, ±inf, `f32::MAX`, 1e30, subnormal, -0, any bits.
fn decode_value(pick: u8, bits: u32) -> f32 {
    match pick % 20 {
        0..10 => f32::from(pick) / 128.0 - 1.0,
        10 => f32::NAN,
        11 => f32::INFINITY,
        12 => f32::NEG_INFINITY,
        13 => f32::MAX,
        14 => -1e30,
        15 => f32::from_bits(1 + bits % 0x007f_ffff),
        16 => -0.0,
        17 => 0.0,
        _ => f32::from_bits(bits),
    }
}

/// A vector of about `want` values: none, one short, exact, one over, or (rarely) a million.
fn decode_len(pick: u16, want: usize) -> usize {
    match pick % 1000 {
        0..50 => 0,
        50..150 => want.saturating_sub(1),
        150..800 => want,
        800..999 => want + 1 + usize::from(pick % 3),
        _ => 1_000_000,
    }
}

/// `len` values: the decoded ones, then mostly ordinary (cheap for a million).
fn decode_values(len: usize, picks: &[(u8, u32)]) -> Vec<f32> {
    let mut values = vec![0.25; len];
    for (slot, &(pick, bits)) in values.iter_mut().zip(picks) {
        *slot = decode_value(pick, bits);
    }
    values
}

type Raw = (
    (u8, u8, u16, bool),
    (bool, u16, Vec<(u8, u32)>),
    (u8, u16, Vec<(u8, u32)>),
);

fn raw() -> impl Strategy<Value = Raw> {
    let values = || prop::collection::vec((any::<u8>(), any::<u32>()), 0..12);
    (
        (any::<u8>(), any::<u8>(), any::<u16>(), any::<bool>()),
        (any::<bool>(), any::<u16>(), values()),
        (any::<u8>(), any::<u16>(), values()),
    )
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// Any feature vector and any model answer: no panic; an action is sent exactly when the
    /// tag is out of view (zeros, the model not asked) or the contract's values are there and
    /// finite and the model answered the right number of finite values; every action sent has
    /// `output_len` finite values, within the unit speed when there is one.
    #[test]
    fn an_action_is_finite_and_sent_exactly_when_answerable(
        ((input_pick, output_pick, speed_pick, raw_speed), (valid, len_pick, feature_picks),
         (model_pick, out_len_pick, output_picks)) in raw()
    ) {
        let input_len = [8, 1, 3, 16][usize::from(input_pick % 4)];
        let output_len = [3, 4, 1][usize::from(output_pick % 3)];
        let unit_speed = (!raw_speed).then(|| f32::from(speed_pick % 1000 + 1) / 1000.0);
        let answering = Answering { input_len, output_len, unit_speed };
        let f = features(valid, decode_values(decode_len(len_pick, input_len), &feature_picks));
        let out_len = decode_len(out_len_pick, output_len);
        let output = decode_values(out_len.min(64), &output_picks);
        let model_fails = model_pick % 16 == 0;

        let asked = Cell::new(false);
        let result = respond(&f, answering, |input| {
            asked.set(true);
            assert_eq!(input, &f.values[..input_len], "fed the contract's prefix");
            if model_fails {
                Err(ModelError::OutputLen { got: 0, want: output_len })
            } else {
                Ok(output.clone())
            }
        });

        let feedable = f.values.get(..input_len).is_some_and(|v| v.iter().all(|x| x.is_finite()));
        prop_assert_eq!(asked.get(), valid && feedable);
        let answered = !model_fails
            && output.len() == output_len
            && output.iter().all(|v| v.is_finite());
        prop_assert_eq!(result.is_ok(), !valid || (feedable && answered), "{:?}", result);
        if let Ok(action) = result {
            prop_assert_eq!(action.len(), output_len);
            prop_assert!(action.iter().all(|v| v.is_finite()), "{:?}", action);
            if let Some(speed) = unit_speed {
                let norm = action.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>().sqrt();
                prop_assert!(norm <= f64::from(speed) * (1.0 + 1e-5), "{} > {}", norm, speed);
            }
            if !valid {
                prop_assert!(action.iter().all(|&v| v == 0.0));
            }
        }
    }
}
