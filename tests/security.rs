//! A secured flow (`up --tls`, docs/security.md) over real Zenoh mutual TLS (its QUIC link)
//! and access control: the
//! scripted human flies the simulated vehicle through the arbiter while other peers try to
//! join or to command it. Asserted from what the vehicle reports (whose command it executes)
//! and what the arbiter reports (its state), each "never" with a positive control: the owning
//! ground station's certificate doing the same thing does move the vehicle, so the test can
//! tell a denial from a peer that never got through.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::UpEvents, *};
use hitl_schemas::{
    ControlSource, ControlTick, FlightMode, Header, VehicleCommand, VehicleState, Velocity,
};
use zenoh::{
    handlers::{RingChannel, RingChannelHandler},
    pubsub::Subscriber,
    sample::Sample,
    Session, Wait,
};

const FLOW: &str = "guarded";

fn certs(dir: &Path, args: &[&str]) {
    let out = Command::new(bin())
        .args(["certs"])
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "certs {args:?}: {}",
        output_text(&out)
    );
}

/// A Zenoh session of this process on the flow's router, with `cert` (a machine directory of
/// `hitl-flow certs issue`) or none, configured by hand as any peer on the network could.
fn session(port: u16, mode: &str, cert: Option<&Path>) -> zenoh::Result<Session> {
    let config = match cert {
        None => format!(
            r#"{{ mode: "{mode}", connect: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},
                 scouting: {{ multicast: {{ enabled: false }} }} }}"#
        ),
        Some(dir) => {
            let name = dir.file_name().unwrap().to_str().unwrap();
            let file = |f: &str| dir.join(f).display().to_string();
            format!(
                r#"{{ mode: "{mode}", connect: {{ endpoints: ["quic/127.0.0.1:{port}"] }},
                     listen: {{ endpoints: ["quic/127.0.0.1:0"] }},
                     scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: true }} }},
                     transport: {{ link: {{ tls: {{
                       root_ca_certificate: "{ca}", enable_mtls: true, verify_name_on_connect: false,
                       listen_certificate: "{cert}", listen_private_key: "{key}",
                       connect_certificate: "{cert}", connect_private_key: "{key}" }} }} }} }}"#,
                ca = file("ca.pem"),
                cert = file(&format!("{name}.pem")),
                key = file(&format!("{name}.key")),
            )
        }
    };
    let mut config = zenoh::Config::from_json5(&config).unwrap();
    if mode == "client" {
        // Fail fast instead of retrying forever: a refused peer is the expected outcome.
        config
            .insert_json5("connect/timeout_ms", r#"{ client: 3000 }"#)
            .unwrap();
    }
    zenoh::open(config).wait()
}

/// A subscription that keeps only the newest samples: one that blocked when full would stall
/// this session's receiving, and with it the publishers that send to it without dropping —
/// the vehicle's own loop.
fn subscribe(session: &Session, key: &str) -> Subscriber<RingChannelHandler<Sample>> {
    session
        .declare_subscriber(key)
        .with(RingChannel::new(256))
        .wait()
        .unwrap()
}

/// Decoded messages of `subscriber` until `want` holds, or the last one seen on timeout. This
/// process's sessions have no access control of their own, so the attackers' wildcard puts
/// reach them too: what does not decode as `M` is one of those, and skipped.
fn until<M: hitl_schemas::Message + std::fmt::Debug>(
    subscriber: &Subscriber<RingChannelHandler<Sample>>,
    timeout: Duration,
    want: impl Fn(&M) -> bool,
) -> Result<M, Option<M>> {
    let deadline = Instant::now() + timeout;
    let mut last = None;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match subscriber.recv_timeout(left) {
            Ok(Some(sample)) => {
                let Ok(message) = hitl_schemas::decode::<M>(&sample.payload().to_bytes()) else {
                    continue;
                };
                if want(&message) {
                    return Ok(message);
                }
                last = Some(message);
            }
            _ => return Err(last),
        }
    }
}

/// What an attacker sends: climb at full speed, as if from the policy — a source the arbiter
/// never uses in a demonstration, so the vehicle reporting it means the command got through.
/// A command as a real sender's looks to the vehicle — a stream of its own, a rising seq, a
/// fresh stamp — so the vehicle would act on it: what stops it is the access rules alone.
fn climb() -> Vec<u8> {
    static SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    hitl_schemas::encode(&VehicleCommand {
        header: Header {
            seq: SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            stamp_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64,
            stream: 0x5ec0_0000_0000_0001,
        },
        mode: FlightMode::Velocity,
        velocity: Velocity {
            vz_m_s: 3.0,
            ..Velocity::default()
        },
        source: ControlSource::Policy,
        chain: Default::default(),
    })
    .unwrap()
}

/// Puts the climb command on each of `keys` from `session` every 10 ms for `period` while
/// watching the vehicle; true if it ever executed one.
fn commands_reach_vehicle(
    session: &Session,
    keys: &[&str],
    states: &Subscriber<RingChannelHandler<Sample>>,
    period: Duration,
) -> bool {
    while states.try_recv().ok().flatten().is_some() {}
    let end = Instant::now() + period;
    while Instant::now() < end {
        for key in keys {
            session.put(*key, climb()).wait().unwrap();
        }
        let executed = until::<VehicleState>(states, Duration::from_millis(10), |s| {
            s.last_command_source == ControlSource::Policy
        });
        if executed.is_ok() {
            return true;
        }
    }
    false
}

fn estop(port: u16, cert: &Path, reset: bool) -> (bool, String) {
    let mut command = Command::new(bin());
    command.args(["estop", FLOW, "--timeout", "1.5", "--tls"]);
    command.arg(cert).env("HITL_ROUTER_PORT", port.to_string());
    if reset {
        command.arg("--reset");
    }
    let out = command.output().unwrap();
    (out.status.success(), output_text(&out))
}

#[test]
fn only_the_owning_ground_station_commands_a_secured_flow() {
    let dir = temp_dir("security");
    certs(&dir, &["init", "--dir", "lab"]);
    certs(
        &dir,
        &["issue", "gcs", "drone1", "intruder", "--dir", "lab"],
    );
    // A CA of somebody else's lab, with a certificate of the same name as ours.
    certs(&dir, &["init", "--dir", "rogue"]);
    certs(&dir, &["issue", "gcs", "--dir", "rogue"]);
    let machine = |lab: &str, name: &str| -> PathBuf { dir.join(lab).join(name) };
    let gcs = machine("lab", "gcs");

    let flow = write(&dir, "flow.yaml", &expert_flight(FLOW, "", ""));
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--tls", gcs.to_str().unwrap()]);
    up.ready("arbiter", Duration::from_secs(30));
    let owner = session(up.port, "peer", Some(&gcs)).unwrap();
    let states = subscribe(&owner, &format!("hitl/{FLOW}/sim/state"));
    until::<VehicleState>(&states, Duration::from_secs(60), |s| {
        s.mode == FlightMode::Velocity && s.last_command_source == ControlSource::Human
    })
    .expect("the scripted human never flew the vehicle");

    eprintln!("security: flying; peers without a lab certificate try to join");
    // No certificate, or a certificate of another CA: the flow's router does not let it in.
    let plain = session(up.port, "client", None);
    assert!(plain.is_err(), "a peer without TLS joined the secured flow");
    let rogue = session(up.port, "client", Some(&machine("rogue", "gcs")));
    assert!(
        rogue.is_err(),
        "a certificate of another CA joined the secured flow"
    );

    // Lab certificates of other machines join and may look, but never command the vehicle:
    // neither on the arbiter's command key nor through wildcards that cover it.
    let command_keys = [
        "hitl/guarded/arbiter/command",
        "hitl/guarded/*/command",
        "hitl/guarded/**",
        "hitl/**",
    ];
    for name in ["intruder", "drone1"] {
        eprintln!("security: the '{name}' certificate puts commands");
        let peer = session(up.port, "peer", Some(&machine("lab", name))).unwrap();
        let seen = subscribe(&peer, &format!("hitl/{FLOW}/sim/state"));
        until::<VehicleState>(&seen, Duration::from_secs(10), |_| true)
            .unwrap_or_else(|_| panic!("the '{name}' certificate could not even join and look"));
        assert!(
            !commands_reach_vehicle(&peer, &command_keys, &states, Duration::from_secs(2)),
            "the vehicle executed a command put by the '{name}' certificate"
        );
    }

    eprintln!("security: e-stop by the owner, reset by another machine");
    // E-stop: the owner's stops the vehicle; another machine's reset does not release it.
    let ticks = subscribe(&owner, &format!("hitl/{FLOW}/arbiter/tick"));
    let (stopped, text) = estop(up.port, &gcs, false);
    assert!(stopped, "the owner's e-stop failed: {text}");
    until::<ControlTick>(&ticks, Duration::from_secs(2), |t| t.state == "e_stop")
        .expect("the arbiter never entered e_stop");
    let (reset, text) = estop(up.port, &machine("lab", "intruder"), true);
    assert!(
        !reset,
        "another machine's certificate reset the e-stop: {text}"
    );
    let released = until::<ControlTick>(&ticks, Duration::from_secs(2), |t| t.state != "e_stop");
    assert!(
        released.is_err(),
        "the arbiter left e_stop after another machine's reset: {released:?}"
    );

    eprintln!("security: the owner resets once the vehicle is down, and commands");
    // Positive controls: the owner's reset and the owner's commands do get through. The vehicle
    // leaves its e-stop only once it has landed.
    until::<VehicleState>(&states, Duration::from_secs(30), |s| {
        s.mode == FlightMode::Landed
    })
    .expect("the e-stopped vehicle never landed");
    let (reset, text) = estop(up.port, &gcs, true);
    assert!(reset, "the owner's reset failed: {text}");
    // Reset on the ground: the arbiter waits, landed, for the next start.
    until::<ControlTick>(&ticks, Duration::from_secs(5), |t| t.state == "landed")
        .expect("the owner's reset did not release the e-stop");
    assert!(
        commands_reach_vehicle(
            &owner,
            &["hitl/guarded/arbiter/command"],
            &states,
            Duration::from_secs(3)
        ),
        "the owner's own commands never reached the vehicle: the denials above prove nothing"
    );
    up.signal(libc::SIGINT);
    up.wait_exit(Duration::from_secs(30));
}

/// What a new user gets wrong with certificates, each refused with what to do.
#[test]
fn certificate_mistakes_are_explained() {
    let dir = temp_dir("certs");
    let run = |args: &[&str]| {
        let out = Command::new(bin())
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap();
        (out.status.success(), output_text(&out))
    };
    let (ok, text) = run(&["certs", "issue", "gcs", "--dir", "lab"]);
    assert!(
        !ok && text.contains("hitl-flow certs init --dir lab"),
        "{text}"
    );
    assert!(run(&["certs", "init", "--dir", "lab"]).0);
    let (ok, text) = run(&["certs", "init", "--dir", "lab"]);
    assert!(!ok && text.contains("--force"), "{text}");
    assert!(run(&["certs", "issue", "gcs", "drone1", "--dir", "lab"]).0);
    let (ok, text) = run(&["certs", "issue", "no/slash", "--dir", "lab"]);
    assert!(!ok && text.contains("cannot be a key chunk"), "{text}");

    // The CA's own directory is no machine's; a renamed certificate names someone else.
    let (ok, text) = run(&["ps", "--tls", "lab"]);
    assert!(
        !ok && text.contains("holds no machine certificate"),
        "{text}"
    );
    let renamed = dir.join("renamed");
    std::fs::create_dir_all(&renamed).unwrap();
    for (from, to) in [
        ("ca.pem", "ca.pem"),
        ("gcs.pem", "pilot.pem"),
        ("gcs.key", "pilot.key"),
    ] {
        std::fs::copy(dir.join("lab/gcs").join(from), renamed.join(to)).unwrap();
    }
    let (ok, text) = run(&["ps", "--tls", "renamed"]);
    assert!(!ok && text.contains("names 'gcs'"), "{text}");
    // An agent must hold its own name's certificate, and name who may command it.
    let (ok, text) = run(&[
        "agent",
        "--name",
        "drone2",
        "--tls",
        "lab/drone1",
        "--allow-gcs",
        "gcs",
    ]);
    assert!(
        !ok && text.contains("hitl-flow certs issue drone2"),
        "{text}"
    );
    let (ok, text) = run(&["agent", "--name", "drone1", "--tls", "lab/drone1"]);
    assert!(!ok && text.contains("--allow-gcs"), "{text}");
    // A secured flow needs its own certificate, not one named like an agent of the flow.
    let flow = write(
        &dir,
        "field.yaml",
        "name: field\nmachines: { edge: { agent: gcs } }\noperators:\n  ticker: { op: ticker, machine: edge }\n",
    );
    let (ok, text) = run(&["up", flow.to_str().unwrap(), "--tls", "lab/gcs"]);
    assert!(!ok && text.contains("names as an agent"), "{text}");
}

/// A Python operator (eclipse-zenoh + cbor2) in a secured flow: its session gets the same
/// certificate and rules from its wiring, and every tick passes through it.
#[test]
fn a_python_operator_works_in_a_secured_flow() {
    let dir = temp_dir("security-python");
    certs(&dir, &["init", "--dir", "lab"]);
    certs(&dir, &["issue", "gcs", "--dir", "lab"]);
    let file = write(&dir, "python.yaml", &python_doubler_flow("python-secured"));
    let gcs = dir.join("lab/gcs");
    let mut up = Running::start(&[
        "up",
        file.to_str().unwrap(),
        "--until",
        "sink",
        "--tls",
        gcs.to_str().unwrap(),
    ]);
    let status = up.wait_exit(Duration::from_secs(60));
    let output = up.output();
    assert!(output.contains(DOUBLED_ALL), "{output}");
    assert!(status.success(), "{status}\n{output}");
}
