//! Two hosts on one machine for `hitl-bench link`: a network namespace for the ground station and
//! one for the companion computer, joined by a veth pair, and programs run inside them. Made by
//! the benchmark and removed again when it ends — also on an error, on Ctrl-C and on SIGTERM;
//! after a SIGKILL the next run removes what a dead run left behind. Needs root and iproute2.

use std::{
    os::unix::fs::MetadataExt,
    path::Path,
    process::{Command, Stdio},
    sync::Arc,
};

use anyhow::Context;

/// The two namespaces, removed when dropped.
#[derive(Debug)]
pub struct Net {
    pub gcs: Host,
    pub edge: Host,
    /// Also held by the signal thread, which removes the namespaces on Ctrl-C.
    names: Arc<[String; 2]>,
}

/// One end of the pair: its namespace, its veth and its address.
#[derive(Debug)]
pub struct Host {
    pub ns: String,
    pub link: String,
    pub addr: &'static str,
}

const PREFIX: &str = "hitl-bench-";

impl Net {
    /// Makes the namespaces, or says why they cannot be made here (not root, no `ip`).
    /// Their names carry this process's pid; the veth's stay within Linux's 15 characters.
    /// On Ctrl-C `also` runs after they are removed (the caller's scratch files).
    pub fn new(also: impl FnOnce() + Send + 'static) -> anyhow::Result<Net> {
        preflight()?;
        remove_leftovers();
        let pid = std::process::id();
        let host = |label: &str, short: &str, addr| Host {
            ns: format!("{PREFIX}{label}-{pid}"),
            link: format!("hb{short}{pid}"),
            addr,
        };
        let (gcs, edge) = (
            host("gcs", "g", "10.77.0.1"),
            host("edge", "e", "10.77.0.2"),
        );
        let names = Arc::new([gcs.ns.clone(), edge.ns.clone()]);
        remove_on_signal(Arc::clone(&names), also)?;
        // From here on, dropping `net` removes whatever part was made.
        let net = Net { gcs, edge, names };
        ip(&["netns", "add", &net.gcs.ns])?;
        ip(&["netns", "add", &net.edge.ns])?;
        // Made inside the namespaces, so nothing is left in the root namespace if we die.
        let (gcs, edge) = (&net.gcs, &net.edge);
        gcs.ip(&[
            "link", "add", &gcs.link, "type", "veth", "peer", "name", &edge.link, "netns", &edge.ns,
        ])
        .context("making the veth pair")?;
        for host in [gcs, edge] {
            let addr = format!("{}/24", host.addr);
            host.ip(&["addr", "add", &addr, "dev", &host.link])?;
            host.ip(&["link", "set", "lo", "up"])?;
            host.ip(&["link", "set", &host.link, "up"])?;
        }
        Ok(net)
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        remove(&self.names);
    }
}

impl Host {
    /// `ip -n NS ARGS`.
    fn ip(&self, args: &[&str]) -> anyhow::Result<()> {
        let mut all = vec!["-n", self.ns.as_str()];
        all.extend_from_slice(args);
        ip(&all)
    }

    /// `program ARGS` to be run inside this namespace (`ip netns exec` enters it and execs the
    /// program, so the child's pid is the program's).
    pub fn command(&self, program: &Path) -> Command {
        let mut command = Command::new("ip");
        command.args(["netns", "exec", &self.ns]).arg(program);
        command
    }
}

/// Root and iproute2, checked before anything is made, each with what to do instead.
fn preflight() -> anyhow::Result<()> {
    // The owner of /proc/self is this process's effective user.
    let uid = std::fs::metadata("/proc/self")
        .context("cannot read /proc/self (is /proc mounted?)")?
        .uid();
    anyhow::ensure!(
        uid == 0,
        "`hitl-bench link` makes two network namespaces and a veth pair, which needs root: run it \
         with sudo (`sudo target/release/hitl-bench link`)"
    );
    let found = Command::new("ip")
        .args(["netns", "list"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    anyhow::ensure!(
        found.is_ok_and(|s| s.success()),
        "`ip netns` is missing or fails: install iproute2 (`apt-get install iproute2`, as \
         scripts/setup does)"
    );
    Ok(())
}

/// Removes the namespaces of earlier runs that were killed before they could (their pid is
/// gone).
fn remove_leftovers() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    let listed = String::from_utf8_lossy(&out.stdout);
    for name in listed.lines().filter_map(|l| l.split_whitespace().next()) {
        if owner(name).is_some_and(|pid| !Path::new(&format!("/proc/{pid}")).exists()) {
            eprintln!("removing namespace {name}, left by a run that was killed");
            let _ = ip(&["netns", "del", name]);
        }
    }
}

/// The pid of the run that made namespace `name` (`hitl-bench-gcs-1234`), if one did.
fn owner(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(PREFIX)?;
    let (label, pid) = rest.split_once('-')?;
    ["gcs", "edge"].contains(&label).then_some(())?;
    pid.parse().ok()
}

/// Deleting a namespace deletes the veth end in it, and with it the pair. A process still
/// inside keeps the namespace alive until it exits, then it is gone.
fn remove(names: &[String; 2]) {
    for name in names {
        let _ = Command::new("ip")
            .args(["netns", "del", name])
            .stderr(Stdio::null())
            .status();
    }
}

/// On Ctrl-C or SIGTERM: remove the namespaces, run `also` and exit (130). The peers in them got the same
/// Ctrl-C from the terminal; after a SIGTERM to this process alone they end by themselves —
/// the receiver once it has its samples or hears nothing for 20 s, the sender a second after
/// the receiver — and the namespaces go with them.
fn remove_on_signal(
    names: Arc<[String; 2]>,
    also: impl FnOnce() + Send + 'static,
) -> anyhow::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the signal thread's runtime")?;
    // Installed here, before any namespace exists, so none is made unwatched.
    let (mut interrupt, mut terminate) = runtime
        .block_on(async {
            Ok::<_, std::io::Error>((
                signal(SignalKind::interrupt())?,
                signal(SignalKind::terminate())?,
            ))
        })
        .context("cannot watch for Ctrl-C")?;
    std::thread::Builder::new()
        .name("netns-cleanup".into())
        .spawn(move || {
            runtime.block_on(async {
                tokio::select! {
                    _ = interrupt.recv() => {}
                    _ = terminate.recv() => {}
                }
            });
            remove(&names);
            also();
            eprintln!(
                "interrupted: namespaces {} and {} removed",
                names[0], names[1]
            );
            std::process::exit(130);
        })
        .context("cannot start the signal thread")?;
    Ok(())
}

fn ip(args: &[&str]) -> anyhow::Result<()> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .context("cannot run `ip` (install iproute2)")?;
    anyhow::ensure!(
        out.status.success(),
        "`ip {}`: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr).trim()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_this_benchmarks_namespaces_have_an_owner() {
        assert_eq!(owner("hitl-bench-gcs-1234"), Some(1234));
        assert_eq!(owner("hitl-bench-edge-7"), Some(7));
        // The e2e tests' namespaces (tests/support/netns.rs) and anything else are left alone.
        assert_eq!(owner("hitl-gcs-1234-0"), None);
        assert_eq!(owner("hitl-bench-other-1234"), None);
        assert_eq!(owner("hitl-bench-gcs-12x"), None);
    }
}
