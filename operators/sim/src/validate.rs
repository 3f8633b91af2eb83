//! Every range and consistency rule of the sim's params, in one place: [`configure`] runs them
//! for `hitl-flow check` (which reports the field with its file and line) and, through the SDK,
//! before `run`, which gets the [`Config`] it made — the durations and the loaded world — so
//! what passes the check is exactly what runs. Every duration is made fallibly: a bad value is
//! an error naming the field, never a panic.

use std::{path::Path, time::Duration};

use hitl_sdk::{range_param, rate_param, timeout_param, ParamsError, Rate};

use crate::{
    spawn::{self, SpawnSet},
    watchdog::Watchdog,
    Engine, ImageParams, Params, TagView, TagViewParams, World,
};

/// The sensor and loop rates have no use beyond this (a physics step takes microseconds).
const MAX_RATE_HZ: f64 = 10_000.0;
/// Rendering a frame takes milliseconds: a faster camera only drops frames.
const MAX_CAMERA_HZ: f64 = 1_000.0;
/// Pixels per image side: beyond it a frame is hundreds of megabytes.
const MAX_IMAGE_SIDE: u32 = 8_192;

/// The params' durations, converted once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Timing {
    pub watchdog: Watchdog,
    pub stop_land_timeout: Duration,
    pub command_max_age: Duration,
    pub physics_period: Duration,
    pub imu_period: Duration,
    pub state_period: Duration,
    /// The camera timer of the sim's loop: each tick steps the physics to the frame's instant
    /// and hands the view to the camera thread.
    pub camera_period: Duration,
}

/// What the sim runs with: its params, checked, the durations they give and the world file
/// they name, loaded.
pub struct Config {
    pub(crate) params: Params,
    pub(crate) timing: Timing,
    pub(crate) world: World,
}

/// Every rule of the params, and the world file (relative to `base`) must be a valid world.
pub(crate) fn configure(mut params: Params, base: &Path) -> Result<Config, ParamsError> {
    let timing = check(&params)?;
    let world = World::load(&base.join(&params.world)).map_err(|e| ParamsError::Invalid {
        path: "world".into(),
        message: e.to_string(),
    })?;
    if let Engine::Pyflyt(engine) = &mut params.engine {
        engine.python = base.join(&engine.python);
        check_pyflyt(&params, &world)?;
    }
    check_starts_in_view(&params, &world)?;
    Ok(Config {
        params,
        timing,
        world,
    })
}

/// Checks every param rule; the durations they give when all hold.
fn check(params: &Params) -> Result<Timing, ParamsError> {
    let timing = Timing {
        watchdog: Watchdog {
            command_timeout: timeout_param("command_timeout_s", params.command_timeout_s)?,
            land_timeout: timeout_param("land_timeout_s", params.land_timeout_s)?,
        },
        stop_land_timeout: timeout_param("stop_land_timeout_s", params.stop_land_timeout_s)?,
        command_max_age: timeout_param("command_max_age_s", params.command_max_age_s)?,
        physics_period: rate_param("physics_hz", params.physics_hz, MAX_RATE_HZ)?,
        imu_period: rate_param("imu_hz", params.imu_hz, MAX_RATE_HZ)?,
        state_period: rate_param("state_hz", params.state_hz, MAX_RATE_HZ)?,
        camera_period: rate_param("camera.rate_hz", params.camera.rate_hz, MAX_CAMERA_HZ)?,
    };
    if timing.watchdog.land_timeout <= timing.watchdog.command_timeout {
        return Err(ParamsError::invalid(
            "land_timeout_s",
            "must be longer than command_timeout_s (hover first, then land)".into(),
        ));
    }
    if let Some(noise) = params.process_noise_m_s {
        range_param("process_noise_m_s", noise, 0.0..=10.0)?;
    }
    if params.write_every == 0 {
        return Err(ParamsError::invalid(
            "write_every",
            "must be at least 1".into(),
        ));
    }
    check_camera(params)?;
    let default_image = ImageParams::default();
    let i = params.image.as_ref().unwrap_or(&default_image);
    // A blur kernel is 5σ wide, the noise is in grey levels, the light level is 1 ± variation.
    range_param("image.blur_px", i.blur_px, 0.0..=20.0)?;
    range_param("image.noise", i.noise, 0.0..=255.0)?;
    range_param("image.light_variation", i.light_variation, 0.0..=1.0)?;
    if let Some(f) = &params.features {
        let side = f64::from(params.camera.width.min(params.camera.height));
        range_param("features.margin_px", f.margin_px, 0.0..=side / 2.0)?;
        range_param("features.noise_px", f.noise_px, 0.0..=side)?;
        range_param("features.dropout", f.dropout, 0.0..=1.0)?;
    }
    Ok(timing)
}

/// Starts a world with `spawn.tag_in_view` cannot find within [`spawn::MAX_DRAWS`] draws would
/// begin with the tag out of view after all: the first episodes of both sets must have one.
fn check_starts_in_view(params: &Params, world: &World) -> Result<(), ParamsError> {
    if !world.spawn.tag_in_view {
        return Ok(());
    }
    let view = TagView::new(world, TagViewParams::default());
    for set in [SpawnSet::Train, SpawnSet::Eval] {
        for episode in 0..STARTS_CHECKED {
            let start = spawn::start(world, &params.camera, set, params.seed, episode);
            if !spawn::shows_tag(&view, &params.camera, &start) {
                return Err(ParamsError::invalid(
                    "world",
                    format!(
                        "spawn.tag_in_view: no start of episode {episode} ({} set) shows the tag \
                         to this camera in {} draws; widen the spawn area, narrow \
                         yaw_offset_deg or move the obstacles",
                        set.name(),
                        spawn::MAX_DRAWS
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The first episodes of each set the check draws (a shipped experiment flies 40).
const STARTS_CHECKED: u64 = 50;

/// What the PyFlyt engine cannot do is an error, not a param quietly ignored; and its
/// interpreter must be there.
fn check_pyflyt(params: &Params, world: &World) -> Result<(), ParamsError> {
    let Engine::Pyflyt(engine) = &params.engine else {
        return Ok(());
    };
    if !engine.python.is_file() {
        return Err(ParamsError::invalid(
            "engine.pyflyt.python",
            format!(
                "no interpreter at {}: make the environment with `scripts/setup --with pyflyt`",
                engine.python.display()
            ),
        ));
    }
    if !params.render {
        return Err(ParamsError::invalid(
            "render",
            "applies to the builtin engine only: PyFlyt's camera process always draws".into(),
        ));
    }
    if params.process_noise_m_s.is_some() {
        return Err(ParamsError::invalid(
            "process_noise_m_s",
            "applies to the builtin engine only: PyFlyt's motors have their own noise".into(),
        ));
    }
    if params.image.is_some() {
        return Err(ParamsError::invalid(
            "image",
            "applies to the builtin engine only: pybullet draws without blur, noise or light \
             variation"
                .into(),
        ));
    }
    if world.gusts.is_some() {
        return Err(ParamsError::invalid(
            "world",
            "the world has gusts, which the pyflyt engine does not simulate: fly it with the \
             builtin engine, or use a world without `gusts`"
                .into(),
        ));
    }
    Ok(())
}

fn check_camera(params: &Params) -> Result<(), ParamsError> {
    let c = &params.camera;
    for (field, side) in [("camera.width", c.width), ("camera.height", c.height)] {
        if !(1..=MAX_IMAGE_SIDE).contains(&side) {
            return Err(ParamsError::invalid(
                field,
                format!("must be pixels in [1, {MAX_IMAGE_SIDE}], got {side}"),
            ));
        }
    }
    for (field, focal) in [("camera.fx", c.fx), ("camera.fy", c.fy)] {
        if !(focal > 0.0 && focal.is_finite()) {
            return Err(ParamsError::invalid(
                field,
                format!("must be a positive number of pixels, got {focal}"),
            ));
        }
    }
    for (field, centre) in [("camera.cx", c.cx), ("camera.cy", c.cy)] {
        if let Some(centre) = centre.filter(|v| !v.is_finite()) {
            return Err(ParamsError::invalid(
                field,
                format!("must be finite, got {centre}"),
            ));
        }
    }
    range_param("camera.pitch_down_deg", c.pitch_down_deg, -90.0..=90.0)?;
    Ok(())
}

/// A loop timer at a rate [`check`] accepted (an error naming the field, should it not have).
pub(crate) fn rate(field: &str, hz: f64) -> Result<Rate, ParamsError> {
    // wall clock: the landing at shutdown in wall time (flow time steps itself)
    Rate::new(hz)
        .ok_or_else(|| ParamsError::invalid(field, format!("must be a positive rate, got {hz}")))
}

/// A params duration in seconds: positive, under a day.
#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn params(extra: serde_json::Value) -> Params {
        let mut value = json!({ "world": "w.yaml" });
        if let (Some(map), Some(extra)) = (value.as_object_mut(), extra.as_object()) {
            map.extend(extra.clone());
        }
        hitl_sdk::parse_params(&value).unwrap()
    }

    #[test]
    fn the_defaults_pass_and_convert() {
        let timing = check(&params(json!({}))).unwrap();
        assert_eq!(timing.physics_period, Duration::from_millis(5));
        assert_eq!(timing.watchdog.command_timeout, Duration::from_millis(300));
    }

    /// Each of these passed the old checks, was checked only in `run` or panicked at start; now
    /// each is an error naming its field.
    #[test]
    fn every_bad_value_names_its_field() {
        for (field, bad) in [
            ("command_timeout_s", json!(1e20)),
            ("command_timeout_s", json!(-1.0)),
            ("land_timeout_s", json!(0.1)),
            ("stop_land_timeout_s", json!(1e300)),
            ("imu_hz", json!(1e-30)),
            ("physics_hz", json!(1e30)),
            ("state_hz", json!(0.0)),
            ("process_noise_m_s", json!(1e300)),
            ("write_every", json!(0)),
        ] {
            let error = check(&params(json!({ field: bad }))).unwrap_err();
            assert_eq!(error.path(), field, "{bad}: {error}");
        }
        for (field, bad) in [
            ("rate_hz", json!(1e-30)),
            ("width", json!(0)),
            ("height", json!(100_000)),
            ("fx", json!(-1.0)),
            ("pitch_down_deg", json!(400.0)),
        ] {
            let error = check(&params(json!({ "camera": { field: bad } }))).unwrap_err();
            assert_eq!(error.path(), format!("camera.{field}"), "{bad}: {error}");
        }
        // Values JSON cannot carry (NaN, the infinities) reach params from YAML.
        type Spoil = fn(&mut Params);
        let spoilt: [(&str, Spoil); 4] = [
            ("camera.cx", |p| p.camera.cx = Some(f64::INFINITY)),
            ("image.blur_px", |p| {
                p.image = Some(ImageParams {
                    blur_px: 1e300,
                    ..Default::default()
                })
            }),
            ("image.noise", |p| {
                p.image = Some(ImageParams {
                    noise: -1.0,
                    ..Default::default()
                })
            }),
            ("image.light_variation", |p| {
                p.image = Some(ImageParams {
                    light_variation: f64::NAN,
                    ..Default::default()
                })
            }),
        ];
        for (field, spoil) in spoilt {
            let mut p = params(json!({}));
            spoil(&mut p);
            let error = check(&p).unwrap_err();
            assert_eq!(error.path(), field, "{error}");
        }
        for (field, bad) in [
            ("margin_px", json!(1e9)),
            ("noise_px", json!(-0.1)),
            ("dropout", json!(1.5)),
        ] {
            let error = check(&params(json!({ "features": { field: bad } }))).unwrap_err();
            assert_eq!(error.path(), format!("features.{field}"), "{bad}: {error}");
        }
    }

    /// A world whose starts cannot show the tag (turned 80–90° away) is refused at `check`,
    /// naming the rule and what to change; the shipped pillar world passes.
    #[test]
    fn a_tag_in_view_world_that_cannot_show_the_tag_is_refused() {
        let worlds = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/worlds"));
        let pillar = json!({ "world": "goto-tag-pillar.yaml" });
        let config = configure(hitl_sdk::parse_params(&pillar).unwrap(), worlds).unwrap();
        assert!(config.world.spawn.tag_in_view);
        let text = std::fs::read_to_string(worlds.join("goto-tag-pillar.yaml"))
            .unwrap()
            .replace("yaw_offset_deg: [0, 22]", "yaw_offset_deg: [80, 90]");
        let dir = std::env::temp_dir().join(format!("hitl-sim-tag-in-view-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("away.yaml"), text).unwrap();
        let away = json!({ "world": "away.yaml" });
        let error = configure(hitl_sdk::parse_params(&away).unwrap(), &dir)
            .err()
            .unwrap();
        assert_eq!(error.path(), "world");
        let message = error.to_string();
        assert!(
            message.contains("spawn.tag_in_view") && message.contains("yaw_offset_deg"),
            "{message}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
