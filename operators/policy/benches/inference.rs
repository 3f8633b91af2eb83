//! Policy inference: p50/p99 of one `Model::infer` (what the operator does per frame) on the
//! shipped policy, against ONNX Runtime's `Session::run` called directly on the same model and
//! inputs, interleaved.
//!
//! `cargo bench -p hitl-op-policy --bench inference` (docs/benchmarks.md).

#![allow(
    clippy::unwrap_used,
    reason = "a benchmark: a failure is a crash with its message"
)]

use std::time::{Duration, Instant};

use hitl_op_policy::{onnxruntime, Contract, Model};
use ort::{session::Session, value::Tensor};

const RUNS: usize = 20_000;

fn percentile(times: &mut [Duration], p: f64) -> f64 {
    times.sort();
    times[((times.len() - 1) as f64 * p) as usize].as_secs_f64() * 1e6
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../policies/goto-tag.onnx");
    let bytes = std::fs::read(path).unwrap();
    let mut model = Model::load(&bytes, &Contract::default(), path).unwrap();
    let environment = onnxruntime::environment().unwrap();
    let mut raw = Session::builder(environment)
        .unwrap()
        .with_intra_threads(1)
        .unwrap()
        .commit_from_memory(&bytes)
        .unwrap();
    let inputs: Vec<Vec<f32>> = (0..64)
        .map(|i| (0..8).map(|k| ((i * 8 + k) % 17) as f32 / 17.0).collect())
        .collect();
    let (mut ours, mut anchor) = (Vec::with_capacity(RUNS), Vec::with_capacity(RUNS));
    for run in 0..RUNS {
        let input = &inputs[run % inputs.len()];
        let start = Instant::now();
        let tensor = Tensor::from_array(([1usize, 8], input.clone())).unwrap();
        let outputs = raw.run(ort::inputs![tensor]).unwrap();
        let (_, values) = outputs[0].try_extract_tensor::<f32>().unwrap();
        assert_eq!(values.len(), 3);
        drop(outputs);
        anchor.push(start.elapsed());
        let start = Instant::now();
        let action = model.infer(input).unwrap();
        ours.push(start.elapsed());
        assert_eq!(action.len(), 3);
    }
    let (o50, o99) = (percentile(&mut ours, 0.5), percentile(&mut ours, 0.99));
    let (a50, a99) = (percentile(&mut anchor, 0.5), percentile(&mut anchor, 0.99));
    println!("| policy inference ({RUNS} runs, goto-tag.onnx) | p50 (µs) | p99 (µs) |");
    println!("|---|---|---|");
    println!("| ONNX Runtime Session::run directly | {a50:.1} | {a99:.1} |");
    println!("| policy operator Model::infer | {o50:.1} | {o99:.1} |");
    println!("| ratio | {:.2} | {:.2} |", o50 / a50, o99 / a99);
}
