//! Hands the physics thread's view of the vehicle to the camera thread. The camera, once its
//! frame is due, waits for the *next* physics step and renders that step's view, so a frame
//! shows the vehicle as it was when rendering began — not up to one physics period earlier,
//! which is latency no stage computes (2–3 ms at 200 Hz, measured by `hitl-bench chain`).

use std::{
    sync::{Condvar, Mutex},
    time::Duration,
};

use crate::camera_loop::View;

pub(crate) struct Shutter {
    state: Mutex<State>,
    stepped: Condvar,
}

struct State {
    view: View,
    /// A step published `view` since the camera last asked for the next one.
    fresh: bool,
}

impl Shutter {
    pub(crate) fn new(view: View) -> Shutter {
        Shutter {
            state: Mutex::new(State { view, fresh: true }),
            stepped: Condvar::new(),
        }
    }

    /// The physics thread: this step's view.
    pub(crate) fn expose(&self, view: View) {
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        state.view = view;
        state.fresh = true;
        drop(state);
        self.stepped.notify_one();
    }

    /// The camera thread: the view of the next physics step, waiting at most `timeout` for it
    /// (then the latest view, so a stalled physics loop never stops the camera).
    pub(crate) fn next_view(&self, timeout: Duration) -> View {
        let mut state = self.state.lock().unwrap_or_else(|e| e.into_inner());
        state.fresh = false;
        let (mut state, _) = self
            .stepped
            .wait_timeout_while(state, timeout, |s| !s.fresh)
            .unwrap_or_else(|e| e.into_inner());
        state.fresh = false;
        state.view
    }
}

#[cfg(test)]
mod tests {
    use std::{sync::Arc, time::Instant};

    use nalgebra::Vector3;

    use super::*;
    use crate::render::Lighting;

    fn view(stamp_ns: u64) -> View {
        View {
            position: Vector3::zeros(),
            yaw: 0.0,
            lighting: Lighting::NEUTRAL,
            stamp_ns,
        }
    }

    #[test]
    fn the_camera_gets_the_step_after_it_asked_not_an_older_one() {
        let shutter = Arc::new(Shutter::new(view(1)));
        shutter.expose(view(2)); // a step before the frame was due
        let physics = {
            let shutter = Arc::clone(&shutter);
            std::thread::Builder::new()
                .name("physics".into())
                .spawn(move || {
                    // Keeps stepping until the camera has taken a view newer than 2.
                    for stamp in 3.. {
                        shutter.expose(view(stamp));
                        std::thread::sleep(Duration::from_millis(1));
                        if stamp > 1000 {
                            break;
                        }
                    }
                })
        }
        .unwrap();
        let taken = shutter.next_view(Duration::from_secs(5));
        assert!(
            taken.stamp_ns >= 3,
            "rendered an old step: {}",
            taken.stamp_ns
        );
        physics.join().unwrap();
    }

    #[test]
    fn a_stalled_physics_loop_gives_the_latest_view_after_the_timeout() {
        let shutter = Shutter::new(view(7));
        let start = Instant::now();
        assert_eq!(shutter.next_view(Duration::from_millis(20)).stamp_ns, 7);
        assert!(start.elapsed() >= Duration::from_millis(20));
    }
}
