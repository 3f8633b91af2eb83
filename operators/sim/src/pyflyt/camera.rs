//! The camera in pybullet: the world (and the tag, drawn from the C library's own tag36h11
//! cells) seen through the sim's pinhole from the pose the sim's loop hands over, as mono8.

use std::{path::Path, time::Duration};

use serde::Deserialize;
use serde_json::json;

use hitl_sdk::worker::{Scripts, Worker};

use super::{
    physics::world_json,
    process::{spec, START_DEADLINE},
    PyflytError, Renderer,
};
use crate::{CameraParams, TagPattern, World};

/// A frame takes tens of milliseconds to draw: a camera silent this long is stuck.
const RENDER_DEADLINE: Duration = Duration::from_secs(5);

pub(crate) struct CameraWorker {
    worker: Worker,
    width: u32,
    height: u32,
}

#[derive(Deserialize)]
struct Frame {
    width: u32,
    height: u32,
}

impl CameraWorker {
    pub(crate) fn start(
        python: &Path,
        scripts: &Scripts,
        world: &World,
        camera: &CameraParams,
        renderer: Renderer,
    ) -> Result<CameraWorker, PyflytError> {
        let init = json!({
            "op": "init",
            "world": world_json(world),
            "tag": tag_json(world),
            "camera": {
                "width": camera.width, "height": camera.height, "fx": camera.fx, "fy": camera.fy,
                "cx": camera.cx, "cy": camera.cy, "pitch_down_deg": camera.pitch_down_deg,
            },
            "renderer": renderer.name(),
        });
        Ok(CameraWorker {
            worker: Worker::start(
                spec(python, scripts, "camera"),
                &init,
                u64::from(camera.width) * u64::from(camera.height),
            )?,
            width: camera.width,
            height: camera.height,
        })
    }

    /// Its answer to `init`, with the renderer it ended up with, logged.
    pub(crate) fn ready(&mut self) -> Result<(), PyflytError> {
        let reply = self.worker.ready(START_DEADLINE)?;
        tracing::info!(
            "engine: pybullet draws the camera ({} renderer, {}×{})",
            reply
                .get("renderer")
                .and_then(serde_json::Value::as_str)
                .unwrap_or("?"),
            self.width,
            self.height
        );
        Ok(())
    }

    /// The view from `position`, facing `yaw`, into `pixels` (width × height, mono8).
    pub(crate) fn render(
        &mut self,
        position: [f64; 3],
        yaw: f64,
        pixels: &mut Vec<u8>,
    ) -> Result<(), PyflytError> {
        let frame: Frame = self.worker.ask_bytes(
            &json!({ "op": "render", "position_m": position, "yaw_rad": yaw }),
            RENDER_DEADLINE,
            pixels,
        )?;
        let expected = u64::from(self.width) * u64::from(self.height);
        if (frame.width, frame.height) != (self.width, self.height)
            || pixels.len() as u64 != expected
        {
            return Err(self.worker.protocol(format!(
                "a {}×{} frame of {} bytes, asked for {}×{}",
                frame.width,
                frame.height,
                pixels.len(),
                self.width,
                self.height
            )));
        }
        Ok(())
    }
}

/// The tag as a textured quad: the outer corners of its white border (bottom-left,
/// bottom-right, top-right, top-left as seen from the front), its outward normal and its cells
/// from the top row, 1 for white.
fn tag_json(world: &World) -> serde_json::Value {
    let pattern = TagPattern::tag36h11(world.target.id);
    let cells = pattern.cells;
    // `size_m` is the black square, `cells - 2` cells wide; the quad has the white border too.
    let grow = cells as f64 / (cells as f64 - 2.0);
    let centre = world.tag_center();
    let corners: Vec<[f64; 3]> = world
        .tag_corners()
        .iter()
        .map(|c| (centre + (c - centre) * grow).into())
        .collect();
    let rows: Vec<Vec<u8>> = (0..cells)
        .map(|row| {
            (0..cells)
                .map(|col| u8::from(pattern.is_white(col, row)))
                .collect()
        })
        .collect();
    let normal: [f64; 3] = world.tag_normal().into();
    json!({ "corners": corners, "normal": normal, "cells": rows })
}
