//! `gaze_filter`: labels each gaze sample as part of a fixation, a saccade, or invalid — the
//! velocity-threshold (I-VT) filter that makes eye-tracker gaze a training signal (thesis §4:
//! saccades and lapses corrupt it). Image coordinates become degrees through the viewing
//! geometry; one `FilteredGaze` per `Gaze`, in order, each a bounded delay after its sample
//! (half a velocity window + the minimum fixation + the longest gap, 145 ms by default). When
//! the tracker goes quiet for that long, what is held comes out as if the stream ended.

mod ivt;
mod params;
mod runs;
mod velocity;
mod viewing;

use std::{collections::VecDeque, path::Path, time::Duration};

use hitl_schemas::{FilteredGaze, Gaze, Header};
use hitl_sdk::{In, Node, NodeError, Operator, Out, ParamsError, PortSpec};

pub use ivt::{classify, Ivt, Settings};
pub use params::{Config, NoiseReduction, Params};
pub use runs::Labelled;
pub use velocity::Sample;
pub use viewing::{Screen, Viewing, Window};

pub struct GazeFilter;

const RAW: In<Gaze> = In::every("raw").gapless();
const GAZE: Out<FilteredGaze> = Out::new("gaze");

/// How often the loop looks whether the tracker went quiet.
const QUIET_CHECK: Duration = Duration::from_millis(20);

enum Event {
    Raw(Gaze),
    Quiet,
}

impl Operator for GazeFilter {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "gaze_filter";
    const SUMMARY: &'static str =
        "labels gaze samples as fixation, saccade or invalid (I-VT velocity threshold)";
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        vec![RAW.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![GAZE.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Config, ParamsError> {
        params::configure(&params)
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let mut events = node.events::<Event>();
        events.on(RAW, Event::Raw)?;
        events.timer(QUIET_CHECK, || Event::Quiet)?;
        let mut out = node.output_for(GAZE)?;
        let quiet_after = Duration::from_nanos(config.settings.delay_ns()).max(QUIET_CHECK);
        let mut filter = Filter::new(config);
        let mut last_arrival = hitl_sdk::now();
        while let Some(event) = events.next() {
            let labelled = match event.value {
                Event::Raw(gaze) => {
                    last_arrival = event.received;
                    filter.push(gaze)
                }
                Event::Quiet
                    if event.received.saturating_duration_since(last_arrival) >= quiet_after =>
                {
                    filter.flush()
                }
                Event::Quiet => Vec::new(),
            };
            for message in labelled {
                out.send(message)?;
            }
        }
        for message in filter.flush() {
            out.send(message)?;
        }
        tracing::info!("{}", filter.summary());
        Ok(())
    }
}

/// The filter over `Gaze` messages: the raw samples wait beside their labels.
struct Filter {
    viewing: Viewing,
    ivt: Ivt,
    waiting: VecDeque<Gaze>,
    labelled: Vec<Labelled>,
    counts: Counts,
}

#[derive(Default)]
struct Counts {
    samples: u64,
    fixation: u64,
    saccade: u64,
    invalid: u64,
    fixations: u64,
}

impl Filter {
    fn new(config: Config) -> Self {
        Filter {
            viewing: config.viewing,
            ivt: Ivt::new(config.settings),
            waiting: VecDeque::new(),
            labelled: Vec::new(),
            counts: Counts::default(),
        }
    }

    fn push(&mut self, gaze: Gaze) -> Vec<FilteredGaze> {
        // A sample off the image, or not finite, is no place the eye looked at in the image.
        let on_image = |v: f32| v.is_finite() && (0.0..=1.0).contains(&v);
        let at = (gaze.valid && on_image(gaze.x) && on_image(gaze.y))
            .then(|| self.viewing.degrees(f64::from(gaze.x), f64::from(gaze.y)));
        let sample = Sample {
            t_ns: gaze.header.stamp_ns,
            at,
        };
        self.waiting.push_back(gaze);
        self.ivt.push(sample, &mut self.labelled);
        self.take()
    }

    fn flush(&mut self) -> Vec<FilteredGaze> {
        self.ivt.flush(&mut self.labelled);
        self.take()
    }

    fn take(&mut self) -> Vec<FilteredGaze> {
        let mut out = Vec::with_capacity(self.labelled.len());
        for labelled in self.labelled.drain(..) {
            // One label per sample, in order: the front sample is the one labelled.
            let Some(gaze) = self.waiting.pop_front() else {
                break;
            };
            self.counts.count(&labelled);
            let valid = labelled.label != hitl_schemas::GazeLabel::Invalid;
            out.push(FilteredGaze {
                header: Header {
                    stamp_ns: gaze.header.stamp_ns,
                    ..Header::default()
                },
                x: if valid { gaze.x } else { 0.0 },
                y: if valid { gaze.y } else { 0.0 },
                valid,
                label: labelled.label,
                fixation: labelled.fixation,
                velocity_deg_s: labelled
                    .speed
                    .map_or(0.0, |speed| speed.min(f64::from(f32::MAX)) as f32),
            });
        }
        out
    }

    fn summary(&self) -> String {
        let c = &self.counts;
        format!(
            "labelled {} samples: {} in {} fixations, {} saccade, {} invalid",
            c.samples, c.fixation, c.fixations, c.saccade, c.invalid
        )
    }
}

impl Counts {
    fn count(&mut self, labelled: &Labelled) {
        use hitl_schemas::GazeLabel::*;
        self.samples += 1;
        match labelled.label {
            Fixation => {
                self.fixation += 1;
                self.fixations = self.fixations.max(labelled.fixation);
            }
            Saccade => self.saccade += 1,
            Invalid => self.invalid += 1,
            Unclassified | Pursuit => {}
        }
    }
}
