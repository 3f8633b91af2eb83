//! Two hosts on one machine: a network namespace for the ground station ("gcs", 10.77.0.1) and
//! one for the companion computer ("edge", 10.77.0.2), joined by a veth pair, and processes run
//! inside them with their output read line by line ([`Collected`]). Needs root and iproute2
//! (`ip`, `tc`).

use std::{
    path::Path,
    process::Command,
    sync::atomic::{AtomicU32, Ordering},
};

use crate::{output_text, Collected};

/// The two namespaces and the veth pair between them, removed again when dropped (also when
/// the test fails).
pub struct Net {
    pub gcs: Host,
    pub edge: Host,
}

/// One end of the pair: its namespace, its veth and its address.
pub struct Host {
    pub ns: String,
    pub link: String,
    pub addr: &'static str,
    label: &'static str,
}

/// What [`Host::netem`] found.
pub enum Netem {
    Applied,
    /// This kernel has no netem qdisc; the reason as `tc` gave it.
    Absent(String),
}

impl Net {
    /// Makes the namespaces, or says why they cannot be made here (not root, no iproute2).
    /// Names carry the test process's pid and a counter, so two tests (or two test binaries)
    /// never share a namespace; interface names stay within Linux's 15 characters.
    pub fn new() -> Result<Net, String> {
        static MADE: AtomicU32 = AtomicU32::new(0);
        let tag = format!(
            "{}-{}",
            std::process::id(),
            MADE.fetch_add(1, Ordering::Relaxed)
        );
        let host = |label, short, addr| Host {
            ns: format!("hitl-{label}-{tag}"),
            link: format!("h{short}{tag}"),
            addr,
            label,
        };
        let net = Net {
            gcs: host("gcs", "g", "10.77.0.1"),
            edge: host("edge", "e", "10.77.0.2"),
        };
        for host in [&net.gcs, &net.edge] {
            // Left over by an earlier test process of the same pid that was killed.
            let _ = ip(&["netns", "del", &host.ns]);
        }
        ip(&["netns", "add", &net.gcs.ns])?;
        ip(&["netns", "add", &net.edge.ns])?;
        // Made inside the namespaces, so a test killed half-way leaves nothing in the root one.
        let (gcs, edge) = (&net.gcs, &net.edge);
        let pair = [
            "link", "add", &gcs.link, "type", "veth", "peer", "name", &edge.link, "netns", &edge.ns,
        ];
        gcs.ip(&pair)
            .unwrap_or_else(|e| panic!("making the veth pair: {e}"));
        for host in [gcs, edge] {
            let addr = format!("{}/24", host.addr);
            for args in [
                vec!["addr", "add", &addr, "dev", &host.link],
                vec!["link", "set", "lo", "up"],
                vec!["link", "set", &host.link, "up"],
            ] {
                host.ip(&args)
                    .unwrap_or_else(|e| panic!("setting up namespace {}: {e}", host.ns));
            }
        }
        Ok(net)
    }
}

impl Net {
    /// [`Net::new`], or `None` after saying why test `test` is skipped; where CI requires
    /// namespaces (`HITL_REQUIRE_NETNS=1`), a missing one is a failure instead of a skip.
    pub fn for_test(test: &str) -> Option<Net> {
        match Net::new() {
            Ok(net) => Some(net),
            Err(reason) if std::env::var_os("HITL_REQUIRE_NETNS").is_some_and(|v| v == "1") => {
                panic!(
                    "{test}: network namespaces are not available here ({reason}), and \
                     HITL_REQUIRE_NETNS=1 requires them; run as root with iproute2"
                )
            }
            Err(reason) => {
                eprintln!(
                    "SKIPPED {test}: network namespaces are not available here ({reason}); run \
                     as root with iproute2 (HITL_REQUIRE_NETNS=1 makes this a failure)"
                );
                None
            }
        }
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it, and with it the pair.
        let _ = ip(&["netns", "del", &self.gcs.ns]);
        let _ = ip(&["netns", "del", &self.edge.ns]);
    }
}

impl Host {
    /// `ip -n NS ARGS`.
    pub fn ip(&self, args: &[&str]) -> Result<(), String> {
        let mut all = vec!["-n", self.ns.as_str()];
        all.extend_from_slice(args);
        ip(&all)
    }

    /// Sets this host's end of the link down: a silent cut, no reset sent.
    pub fn link_down(&self) {
        self.ip(&["link", "set", &self.link, "down"])
            .unwrap_or_else(|e| panic!("cutting the link: {e}"));
    }

    /// Puts a netem qdisc with `args` (`delay 50ms 20ms loss 5%`) on this host's end of the
    /// link, so packets leaving it are delayed and lost. Where the kernel lacks netem, loads
    /// `sch_netem` if it can and tries once more before reporting it absent; any other
    /// failure of `tc` is an error.
    pub fn netem(&self, args: &[&str]) -> Result<Netem, String> {
        let mut tried_module = false;
        loop {
            let mut all = vec!["-n", &self.ns, "qdisc", "add", "dev", &self.link, "root"];
            all.push("netem");
            all.extend_from_slice(args);
            match run("tc", &all) {
                Ok(()) => return Ok(Netem::Applied),
                Err(e) if e.contains("kind is unknown") && !tried_module => {
                    // No modprobe, or no module: the retry fails the same way.
                    let _ = Command::new("modprobe").arg("sch_netem").output();
                    tried_module = true;
                }
                Err(e) if e.contains("kind is unknown") => return Ok(Netem::Absent(e)),
                Err(e) => return Err(e),
            }
        }
    }

    /// `tc qdisc show` of this host's end of the link (for messages).
    pub fn qdisc(&self) -> String {
        Command::new("tc")
            .args(["-n", &self.ns, "qdisc", "show", "dev", &self.link])
            .output()
            .map_or_else(|e| format!("cannot run `tc`: {e}"), |out| output_text(&out))
            .trim()
            .to_owned()
    }

    /// Starts `program ARGS` inside this namespace; its lines are echoed to stderr prefixed
    /// with the host's name.
    pub fn start(&self, program: &Path, args: &[&str], envs: &[(&str, &str)]) -> Collected {
        // `ip netns exec` enters the namespace and execs the program: the child's pid is the
        // program's.
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", &self.ns])
            .arg(program)
            .args(args)
            .env("NO_COLOR", "1")
            .envs(envs.iter().copied());
        Collected::spawn(&mut command, &format!("{} ", self.label))
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    run("ip", args)
}

fn run(program: &str, args: &[&str]) -> Result<(), String> {
    let out = Command::new(program)
        .args(args)
        .output()
        .map_err(|e| format!("cannot run `{program}`: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`{program} {}`: {}",
            args.join(" "),
            output_text(&out).trim()
        ))
    }
}
