//! The safety core end to end, over real Zenoh and real processes, asserted from what the
//! simulated vehicle itself reports (its state: the mode it flies in and whose command it
//! executes): kill -9 the human, the policy or the arbiter during autonomous flight and the
//! vehicle hovers within 200 ms, then lands; `hitl-flow estop` lands it, also with the arbiter
//! dead; an intervention by the scripted human shows in `EpisodeEvent`s and `ControlTick`s, and
//! control returns to the policy after the hand-back.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::UpEvents, watch::Watch, *};
use hitl_schemas::{
    ControlSource, ControlTick, EpisodeEvent, EpisodeEventKind, FlightMode, InterventionCause,
    VehicleState,
};
use zenoh::Session;

const HOVER_BUDGET: Duration = Duration::from_millis(200);

struct Flight {
    up: UpEvents,
    _session: Session,
    states: Watch<VehicleState>,
    name: String,
}

/// Starts a rollout flow in which the expert holds the deadman and never takes over, and waits
/// until the policy flies the vehicle.
fn autonomous(name: &str, arbiter_params: &str) -> Flight {
    let dir = temp_dir(name);
    let flow = write(
        &dir,
        "flow.yaml",
        &rollout_flight(
            name,
            "spawn_set: eval, seed: 3",
            "supervise: false",
            arbiter_params,
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap()]);
    up.ready("arbiter", Duration::from_secs(30));
    let session = client(up.port);
    let states = Watch::<VehicleState>::new(&session, format!("hitl/{name}/sim/state"));
    states.until("flown by the policy", Duration::from_secs(60), |s| {
        s.mode == FlightMode::Velocity && s.last_command_source == ControlSource::Policy
    });
    Flight {
        up,
        _session: session,
        states,
        name: name.into(),
    }
}

impl Flight {
    /// Kills `operator` and asserts hover within the budget, then landing.
    fn kill_and_expect_hover_then_land(&mut self, operator: &str, land_within: Duration) {
        let pid = self.up.started(operator, Duration::from_secs(5));
        send_signal(pid, libc::SIGKILL);
        let killed = Instant::now();
        let (state, at) = self.states.until("hovering", Duration::from_secs(2), |s| {
            s.mode == FlightMode::Hover
        });
        let hovered = at.duration_since(killed);
        eprintln!(
            "{}: kill -9 {operator} → hover after {:.0} ms ({:?})",
            self.name,
            hovered.as_secs_f64() * 1e3,
            state.last_command_source
        );
        assert!(
            hovered < HOVER_BUDGET,
            "hover took {hovered:?} after killing {operator}"
        );
        self.states.until("landing", land_within, |s| {
            matches!(s.mode, FlightMode::Landing | FlightMode::Landed)
        });
        let (landed, _) = self.states.until("landed", Duration::from_secs(10), |s| {
            s.mode == FlightMode::Landed
        });
        assert!(landed.altitude_m.abs() < 1e-6, "{landed:?}");
        eprintln!(
            "{}: landed {:.1} s after the kill",
            self.name,
            killed.elapsed().as_secs_f64()
        );
    }

    fn estop(&self, reset: bool) -> std::process::Output {
        let port = self.up.port.to_string();
        let mut args = vec!["estop", &self.name, "--port", &port];
        if reset {
            args.push("--reset");
        }
        Command::new(bin()).args(&args).output().unwrap()
    }
}

impl Drop for Flight {
    fn drop(&mut self) {
        self.up.signal(libc::SIGINT);
        let _ = self.up.child.wait();
    }
}

#[test]
fn killing_the_human_or_the_policy_hovers_then_lands() {
    // The failsafe hovers 1 s before it lands.
    let params = "failsafe_land_s: 1.0";
    let mut flight = autonomous("kill-human", params);
    flight.kill_and_expect_hover_then_land("expert", Duration::from_secs(3));
    drop(flight);
    let mut flight = autonomous("kill-policy", params);
    flight.kill_and_expect_hover_then_land("policy", Duration::from_secs(3));
}

#[test]
fn killing_the_arbiter_hovers_on_the_vehicle_watchdog_then_lands() {
    let mut flight = autonomous("kill-arbiter", "");
    // The sim's own watchdog: hover after 0.1 s without commands, land after 1.5 s.
    flight.kill_and_expect_hover_then_land("arbiter", Duration::from_secs(3));
}

#[test]
fn estop_lands_the_vehicle_also_with_the_arbiter_dead() {
    let flight = autonomous("estop", "");
    let asked = Instant::now();
    let out = flight.estop(false);
    let text = output_text(&out);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("arbiter") && text.contains("sim"),
        "both answer: {text}"
    );
    let (_, at) = flight.states.until("landing", Duration::from_secs(2), |s| {
        matches!(s.mode, FlightMode::Landing | FlightMode::Landed)
    });
    eprintln!(
        "estop → landing after {:.0} ms",
        at.duration_since(asked).as_secs_f64() * 1e3
    );
    drop(flight);

    // The arbiter dies first; the vehicle operator answers the e-stop alone and lands at once,
    // before its watchdog would (1.5 s).
    let mut flight = autonomous("estop-alone", "");
    let arbiter = flight.up.started("arbiter", Duration::from_secs(5));
    send_signal(arbiter, libc::SIGKILL);
    let killed = Instant::now();
    flight
        .states
        .until("hovering", Duration::from_secs(2), |s| {
            s.mode == FlightMode::Hover
        });
    let out = flight.estop(false);
    let text = output_text(&out);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("sim"), "the vehicle answers: {text}");
    let (_, at) = flight.states.until("landing", Duration::from_secs(2), |s| {
        matches!(s.mode, FlightMode::Landing | FlightMode::Landed)
    });
    let since_kill = at.duration_since(killed);
    assert!(
        since_kill < Duration::from_millis(1400),
        "landing began {since_kill:?} after the kill: that is the watchdog, not the e-stop"
    );
}

#[test]
fn an_intervention_shows_in_episode_events_and_ticks_and_control_returns_to_the_policy() {
    let name = "intervene";
    let dir = temp_dir(name);
    // A fussy pilot: takes over whenever the tag is 8° off the nose, hands back within 7° (its
    // own yaw deadband is 4°, so it does line up that well, also on a loaded machine where its
    // heading wobbles more). An episode may still end in success before a hand-back; the next
    // takeover gets its chance.
    let flow = write(
        &dir,
        "flow.yaml",
        &rollout_flight(
            name,
            "spawn_set: eval, seed: 3",
            "takeover_bearing_deg: 8.0, handback_bearing_deg: 7.0, handback_s: 0.2",
            "",
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap()]);
    up.ready("arbiter", Duration::from_secs(30));
    let session = client(up.port);
    let events = Watch::<EpisodeEvent>::new(&session, format!("hitl/{name}/arbiter/episode"));
    let ticks = Watch::<ControlTick>::new(&session, format!("hitl/{name}/arbiter/tick"));

    let (started, _) = events.until("an intervention", Duration::from_secs(90), |e| {
        e.kind == EpisodeEventKind::InterventionStarted
    });
    assert_eq!(
        started.cause,
        InterventionCause::DeadmanRelease,
        "{started:?}"
    );
    let (tick, _) = ticks.until("a tick of the intervention", Duration::from_secs(5), |t| {
        t.intervention
    });
    assert_eq!(tick.source, ControlSource::Human, "{tick:?}");
    assert_eq!(
        tick.intervention_cause,
        InterventionCause::DeadmanRelease,
        "{tick:?}"
    );
    assert!(!tick.deadman, "{tick:?}");
    assert!(
        tick.policy_command.is_some(),
        "the policy keeps computing: {tick:?}"
    );

    // Every intervention seen on the way, so the hand-back can be matched with its takeover.
    let taken_over = std::cell::RefCell::new(vec![started.episode_id]);
    let (ended, _) = events.until("the hand-back", Duration::from_secs(90), |e| {
        if e.kind == EpisodeEventKind::InterventionStarted {
            taken_over.borrow_mut().push(e.episode_id);
        }
        e.kind == EpisodeEventKind::InterventionEnded
    });
    assert!(
        taken_over.borrow().contains(&ended.episode_id),
        "a hand-back without its takeover: {ended:?}, takeovers in {:?}",
        taken_over.borrow()
    );
    let (tick, _) = ticks.until("the policy in control again", Duration::from_secs(5), |t| {
        t.source == ControlSource::Policy
    });
    assert!(tick.deadman && !tick.intervention, "{tick:?}");
    // The command it sent carries its provenance: the frame's way through each operator.
    let chain = &tick.command_chain;
    let operators: Vec<&str> = chain.hops.iter().map(|h| h.operator.as_str()).collect();
    assert_eq!(
        operators,
        ["sim", "apriltag", "policy", "arbiter"],
        "{chain:?}"
    );
    assert_eq!(chain.hops[3].seq, tick.command_seq, "{chain:?}");
    let mut stamps = vec![chain.origin_ns, chain.hops[0].sent_ns];
    for hop in &chain.hops[1..] {
        stamps.extend([hop.received_ns, hop.sent_ns]);
    }
    assert!(
        chain.origin_ns > 0 && stamps.windows(2).all(|w| w[0] <= w[1]),
        "stamps in order on one clock: {chain:?}"
    );
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(30)).success(),
        "{}",
        up.output()
    );
}
