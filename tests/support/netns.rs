//! Two hosts on one machine: a network namespace for the ground station ("gcs", 10.77.0.1) and
//! one for the companion computer ("edge", 10.77.0.2), joined by a veth pair, and processes run
//! inside them with their output read line by line. Needs root and iproute2 (`ip`, `tc`).

use std::{
    io::{BufRead, BufReader},
    path::Path,
    process::{Child, Command, ExitStatus, Stdio},
    sync::{
        atomic::{AtomicU32, Ordering},
        mpsc::{self, Receiver},
    },
    time::{Duration, Instant},
};

use crate::{output_text, send_signal};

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
    pub fn start(&self, program: &Path, args: &[&str], envs: &[(&str, &str)]) -> InNs {
        InNs::start(self, program, args, envs)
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

/// A process running inside a namespace, its output collected. Killed when dropped.
pub struct InNs {
    pub child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl InNs {
    fn start(host: &Host, program: &Path, args: &[&str], envs: &[(&str, &str)]) -> InNs {
        // `ip netns exec` enters the namespace and execs the program: the child's pid is the
        // program's.
        let mut child = Command::new("ip")
            .args(["netns", "exec", &host.ns])
            .arg(program)
            .args(args)
            .env("NO_COLOR", "1")
            .envs(envs.iter().copied())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot run `ip netns exec`: {e}"));
        // Unbounded: a full channel would stall the process under test.
        #[allow(clippy::disallowed_methods, reason = "see above")]
        let (tx, lines) = mpsc::channel();
        let streams = [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ];
        for stream in streams.into_iter().flatten() {
            let (tx, label) = (tx.clone(), host.label);
            std::thread::Builder::new()
                .name("ns-output".into())
                .spawn(move || {
                    for line in BufReader::new(stream).lines().map_while(Result::ok) {
                        eprintln!("  {label} | {line}");
                        let _ = tx.send(line);
                    }
                })
                .unwrap_or_else(|e| panic!("cannot start a reader thread: {e}"));
        }
        InNs {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn signal(&self, signal: libc::c_int) {
        send_signal(self.pid(), signal);
    }

    /// Waits for a line containing `needle`, already seen or new; panics with everything seen
    /// so far on timeout.
    pub fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        if let Some(line) = self.seen.iter().find(|l| l.contains(needle)) {
            return line.clone();
        }
        self.wait_for_new(needle, timeout)
    }

    /// Like [`InNs::wait_for`], for a line that has not been seen yet.
    pub fn wait_for_new(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(_) => panic!(
                    "no new line containing {needle:?} within {timeout:?}; output:\n{}",
                    self.output()
                ),
            }
        }
    }

    /// The pid in the line `… {prefix} (pid N)` (`drone1 | started 'sim'`).
    pub fn started_pid(&mut self, prefix: &str, timeout: Duration) -> u32 {
        let needle = format!("{prefix} (pid ");
        let line = self.wait_for(&needle, timeout);
        let after = line.rsplit("(pid ").next().unwrap_or_default();
        after
            .trim_end_matches(')')
            .parse()
            .unwrap_or_else(|_| panic!("no pid in {line:?}"))
    }

    /// Waits for the process to exit, collecting the rest of its output.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().ok().flatten() {
                // Drain what the reader threads still hold.
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                return status;
            }
            match self.lines.recv_timeout(Duration::from_millis(20)) {
                Ok(line) => self.seen.push(line),
                Err(_) if Instant::now() > deadline => panic!(
                    "did not exit within {timeout:?}; output:\n{}",
                    self.output()
                ),
                Err(_) => {}
            }
        }
    }

    /// All output so far as one string.
    pub fn output(&self) -> String {
        self.seen.join("\n")
    }
}

impl Drop for InNs {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
