//! The Olympe process: started, connected within `connect_timeout_s`, then one `tick` per
//! piloting period (the percentages and a one-shot action out; the drone's report and the video
//! frames decoded since back).

use std::{net::IpAddr, path::Path, time::Duration};

use hitl_schemas::{Header, Image, ImageEncoding};
use hitl_sdk::worker::{Scripts, Worker, WorkerError, WorkerSpec};
use serde::Deserialize;
use serde_json::json;

use crate::{
    frames::body_flu,
    pilot::{Action, FlyingState, Seen},
    velocity::Percent,
    AnafiError, DroneSettings,
};

const FILES: [(&str, &str); 1] = [("anafi.py", include_str!("../olympe/anafi.py"))];
/// A tick is a few Olympe calls: a process silent this long is stuck.
const TICK_DEADLINE: Duration = Duration::from_secs(2);
/// The largest frame taken: the Anafi streams 1280×720.
const MAX_FRAME_BYTES: u64 = 4096 * 2160;
/// Frames one tick may carry (the process keeps the newest four).
const MAX_FRAMES: u64 = 4;

pub(crate) struct Olympe {
    worker: Worker,
}

/// What the drone last said, as the process reports it.
#[derive(Debug, Default, Deserialize)]
pub(crate) struct Report {
    pub connected: bool,
    pub speed_ned_m_s: Option<[f64; 3]>,
    pub yaw_rad: Option<f64>,
    pub altitude_m: Option<f64>,
    pub battery_percent: Option<f64>,
    pub flying: Option<String>,
}

impl Report {
    pub(crate) fn seen(&self) -> Seen {
        let velocity_body_m_s = match (self.speed_ned_m_s, self.yaw_rad) {
            (Some(speed), Some(yaw)) if speed.iter().all(|x| x.is_finite()) && yaw.is_finite() => {
                Some(body_flu(speed, yaw))
            }
            _ => None,
        };
        let flying = match self.flying.as_deref() {
            None | Some("landed") => FlyingState::Landed,
            Some("takingoff" | "usertakeoff") => FlyingState::TakingOff,
            Some("hovering") => FlyingState::Hovering,
            Some("flying") => FlyingState::Flying,
            Some("landing") => FlyingState::Landing,
            Some(_) => FlyingState::Other,
        };
        Seen {
            flying,
            velocity_body_m_s,
        }
    }
}

#[derive(Debug, Deserialize)]
pub(crate) struct FrameMeta {
    pub grab_ns: u64,
    pub width: u32,
    pub height: u32,
}

#[derive(Debug, Deserialize)]
pub(crate) struct TickReply {
    pub state: Option<Report>,
    pub frames: Vec<FrameMeta>,
    pub dropped: u64,
    pub video_ended: bool,
}

/// The frames of one reply as images: each its Y plane, `width` × `height` bytes in turn of
/// `pixels`, stamped when Pdraw handed it over. An empty frame is skipped; the bytes were
/// counted against the frames when the reply was read.
pub(crate) fn images(frames: &[FrameMeta], pixels: &[u8]) -> Vec<Image> {
    let mut at = 0;
    let mut out = Vec::with_capacity(frames.len());
    for frame in frames {
        let len = frame.width as usize * frame.height as usize;
        let Some(plane) = pixels.get(at..at + len) else {
            break;
        };
        at += len;
        if len == 0 {
            continue;
        }
        out.push(Image {
            header: Header {
                stamp_ns: frame.grab_ns,
                ..Header::default()
            },
            width: frame.width,
            height: frame.height,
            encoding: ImageEncoding::Mono8,
            data: plane.to_vec().into(),
            ..Image::default()
        });
    }
    out
}

impl Olympe {
    /// Starts the process and connects to the drone at `ip`, within `connect_timeout`.
    pub(crate) fn connect(
        python: &Path,
        ip: IpAddr,
        video: bool,
        settings: &DroneSettings,
        connect_timeout: Duration,
    ) -> Result<Olympe, AnafiError> {
        let scripts = Scripts::write("the Olympe process", "hitl-anafi-", &FILES)?;
        let init = json!({
            "op": "init",
            "ip": ip.to_string(),
            "video": video,
            "settings": {
                "max_tilt_deg": settings.max_tilt_deg,
                "max_vertical_speed_m_s": settings.max_vertical_speed_m_s,
                "max_rotation_speed_deg_s": settings.max_rotation_speed_deg_s,
            },
        });
        let mut worker = Worker::start(
            WorkerSpec {
                what: "the Olympe process".into(),
                python: python.to_owned(),
                script: scripts.path("anafi.py"),
                args: Vec::new(),
                setup: "make its environment with `scripts/setup --with anafi` (or point \
                        `python` at one)"
                    .into(),
                hang: "a driver that hangs would stop the watchdog and the e-stop".into(),
            },
            &init,
            MAX_FRAMES * MAX_FRAME_BYTES,
        )?;
        match worker.ready(connect_timeout) {
            Ok(reply) => {
                tracing::info!(
                    "connected to the Anafi at {ip} (Olympe {})",
                    reply
                        .get("olympe")
                        .and_then(serde_json::Value::as_str)
                        .unwrap_or("?")
                );
            }
            Err(WorkerError::Hung { after, .. }) => return Err(AnafiError::NoAnswer { ip, after }),
            Err(WorkerError::Refused { message, .. }) if message.contains("no drone answered") => {
                return Err(AnafiError::NoAnswer {
                    ip,
                    after: connect_timeout,
                })
            }
            Err(e) => return Err(e.into()),
        }
        Ok(Olympe { worker })
    }

    /// One piloting period: `percent` for `piloting_time`, and `action` once.
    pub(crate) fn tick(
        &mut self,
        percent: Percent,
        piloting_time: Duration,
        action: Option<Action>,
        pixels: &mut Vec<u8>,
    ) -> Result<TickReply, AnafiError> {
        let action = action.map(|a| match a {
            Action::TakeOff => "takeoff",
            Action::Land => "land",
        });
        let reply: TickReply = self.worker.ask_bytes(
            &json!({
                "op": "tick",
                "pcmd": [percent.roll, percent.pitch, percent.yaw, percent.gaz],
                "piloting_time_s": piloting_time.as_secs_f64(),
                "action": action,
            }),
            TICK_DEADLINE,
            pixels,
        )?;
        let expected: u64 = reply
            .frames
            .iter()
            .map(|f| u64::from(f.width) * u64::from(f.height))
            .sum();
        if expected != pixels.len() as u64 || reply.frames.len() as u64 > MAX_FRAMES {
            return Err(self
                .worker
                .protocol(format!(
                    "{} frames announced as {expected} bytes, {} sent",
                    reply.frames.len(),
                    pixels.len()
                ))
                .into());
        }
        Ok(reply)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(number: u64, width: u32, height: u32) -> FrameMeta {
        FrameMeta {
            grab_ns: 1_000 + number,
            width,
            height,
        }
    }

    #[test]
    fn each_frame_is_its_own_plane_in_turn_and_an_empty_one_is_skipped() {
        let pixels: Vec<u8> = [vec![1u8; 6], vec![2u8; 4]].concat();
        let frames = [meta(0, 3, 2), meta(1, 0, 0), meta(2, 2, 2)];
        let got = images(&frames, &pixels);
        assert_eq!(got.len(), 2);
        assert_eq!(
            (got[0].width, got[0].height, got[0].header.stamp_ns),
            (3, 2, 1_000)
        );
        assert!(got[0].data.iter().all(|&b| b == 1) && got[0].data.len() == 6);
        assert_eq!(
            (got[1].width, got[1].height, got[1].header.stamp_ns),
            (2, 2, 1_002)
        );
        assert!(got[1].data.iter().all(|&b| b == 2) && got[1].data.len() == 4);
        assert!(got.iter().all(|i| i.encoding == ImageEncoding::Mono8));
    }

    #[test]
    fn bytes_short_of_a_frame_end_the_frames_there() {
        let got = images(&[meta(0, 2, 2), meta(1, 2, 2)], &[0u8; 6]);
        assert_eq!(got.len(), 1);
    }

    #[test]
    fn the_report_turns_ned_into_flu_and_names_the_flying_state() {
        let report = Report {
            connected: true,
            speed_ned_m_s: Some([0.0, 1.0, -0.5]),
            yaw_rad: Some(std::f64::consts::FRAC_PI_2),
            flying: Some("flying".into()),
            ..Report::default()
        };
        let seen = report.seen();
        assert_eq!(seen.flying, FlyingState::Flying);
        let v = seen.velocity_body_m_s.unwrap_or_default();
        assert!((v[0] - 1.0).abs() < 1e-9 && v[1].abs() < 1e-9 && (v[2] - 0.5).abs() < 1e-9);
        let absurd = Report {
            speed_ned_m_s: Some([f64::NAN, 0.0, 0.0]),
            yaw_rad: Some(0.0),
            flying: Some("emergency_landing".into()),
            ..Report::default()
        };
        assert_eq!(absurd.seen().velocity_body_m_s, None, "NaN is no speed");
        assert_eq!(absurd.seen().flying, FlyingState::Other);
        assert_eq!(Report::default().seen().flying, FlyingState::Landed);
    }
}
