//! Network namespaces as stand-in machines for multi-host tests (Linux, needs root and
//! iproute2).
//!
//! [`Hosts::new`] creates one namespace per host, all joined to a *switch* namespace that holds
//! a Linux bridge: the cell network `10.77.0.0/24`, host `i` (from 0) at `10.77.0.<i + 1>`
//! ([`Host::addr`]). Each host also gets a private point-to-point link to the namespace of the
//! test process itself, the *observer link* (a `/28` in `10.78.<pid % 250>.0/24`; the pid keeps
//! two test processes apart), so that a `Monitor` in the test process sees every host even
//! while a host's cell link is cut. Zenoh peers do not relay for each other, so the observer
//! never carries traffic between the hosts. Every namespace has `lo` up.
//!
//! Names carry the test process's pid and a count (`armada-e2e-<pid>-<n>-<host>`). Dropping [`Hosts`] — also
//! while unwinding from a failed assertion — kills whatever still runs in its namespaces and
//! deletes them, which destroys their veth pairs too. Namespaces left by an earlier run that
//! crashed (their pid no longer runs) are removed first.
//!
//! Declare the [`Hosts`] before the processes and monitors that use it, so that they are
//! dropped first.

use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

/// Prefix of every namespace these helpers create.
pub const PREFIX: &str = "armada-e2e-";

/// Whether namespace tests can run here: effective uid 0 and a working `ip` (iproute2).
pub fn available() -> bool {
    let root = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
        })
        .unwrap_or(false);
    root && Command::new("ip")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A failed `ip` invocation (or one that could not start).
#[derive(Debug)]
pub struct IpError {
    /// The arguments given to `ip`.
    pub args: Vec<String>,
    /// What went wrong: its standard error, or why it did not run.
    pub detail: String,
}

impl std::fmt::Display for IpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ip {}: {}", self.args.join(" "), self.detail.trim())
    }
}

impl std::error::Error for IpError {}

/// Runs `ip ARGS...` and returns its standard output.
pub fn ip(args: &[&str]) -> Result<String, IpError> {
    let err = |detail: String| IpError {
        args: args.iter().map(|a| a.to_string()).collect(),
        detail,
    };
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| err(e.to_string()))?;
    if !out.status.success() {
        return Err(err(String::from_utf8_lossy(&out.stderr).into_owned()));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// One stand-in machine.
#[derive(Debug, Clone)]
pub struct Host {
    /// The name the test gives it (e.g. `h1`).
    pub name: String,
    /// Its network namespace.
    pub ns: String,
    /// Its address on the cell network (`10.77.0.<i + 1>`).
    pub addr: String,
    /// Its own address on its observer link.
    pub observer_link_addr: String,
    /// The test process's address on that link (where a monitor of the test listens).
    pub observer_addr: String,
    /// Its port on the switch's bridge (in the switch namespace).
    switch_port: String,
}

/// A set of hosts on one switched cell network; everything is removed on drop.
#[derive(Debug)]
pub struct Hosts {
    hosts: Vec<Host>,
    switch: String,
    namespaces: Vec<String>,
    /// The observer links' ends in the test's own namespace.
    root_links: Vec<String>,
}

fn pid_running(pid: &str) -> bool {
    Path::new("/proc").join(pid).exists()
}

fn namespaces() -> Vec<String> {
    ip(&["netns", "list"])
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// Kills every process in `ns` (by pid) and deletes it; errors are ignored (best effort).
fn remove_namespace(ns: &str) {
    for pid in ip(&["netns", "pids", ns]).unwrap_or_default().lines() {
        let pid = pid.trim();
        if !pid.is_empty() && pid.chars().all(|c| c.is_ascii_digit()) {
            let _ = Command::new("kill").args(["-9", pid]).status();
        }
    }
    let _ = ip(&["netns", "delete", ns]);
}

/// Removes namespaces with [`PREFIX`] whose test process no longer runs.
pub fn remove_stale() {
    for ns in namespaces() {
        let Some(rest) = ns.strip_prefix(PREFIX) else {
            continue;
        };
        let pid = rest.split('-').next().unwrap_or_default();
        if pid.parse::<u32>().is_ok() && pid != std::process::id().to_string() && !pid_running(pid)
        {
            remove_namespace(&ns);
        }
    }
}

impl Hosts {
    /// Creates the switch and one host namespace per name (at most 13 hosts), after removing
    /// stale namespaces of earlier runs.
    pub fn new(names: &[&str]) -> Result<Hosts, IpError> {
        remove_stale();
        static COUNT: AtomicU32 = AtomicU32::new(0);
        let pid = std::process::id();
        let n = COUNT.fetch_add(1, Ordering::Relaxed) % 1000;
        let net = pid % 250;
        let run = format!("{PREFIX}{pid}-{n}");
        let mut hosts = Hosts {
            hosts: Vec::new(),
            switch: format!("{run}-switch"),
            namespaces: Vec::new(),
            root_links: Vec::new(),
        };
        if names.len() > 13 {
            return Err(IpError {
                args: Vec::new(),
                detail: format!("{} hosts asked for, at most 13 fit", names.len()),
            });
        }
        // On an error, `hosts` is dropped and removes what was made so far.
        let sw = hosts.switch.clone();
        ip(&["netns", "add", &sw])?;
        hosts.namespaces.push(sw.clone());
        ip(&["-n", &sw, "link", "set", "lo", "up"])?;
        ip(&["-n", &sw, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &sw, "link", "set", "br0", "up"])?;
        for (i, name) in names.iter().enumerate() {
            let ns = format!("{run}-{name}");
            ip(&["netns", "add", &ns])?;
            hosts.namespaces.push(ns.clone());
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            // The cell network: host `cell0` <-> switch port `p<i>` on the bridge.
            let port = format!("p{i}");
            ip(&[
                "link", "add", "cell0", "netns", &ns, "type", "veth", "peer", "name", &port,
                "netns", &sw,
            ])?;
            ip(&["-n", &sw, "link", "set", &port, "master", "br0"])?;
            ip(&["-n", &sw, "link", "set", &port, "up"])?;
            let addr = format!("10.77.0.{}", i + 1);
            ip(&[
                "-n",
                &ns,
                "addr",
                "add",
                &format!("{addr}/24"),
                "dev",
                "cell0",
            ])?;
            ip(&["-n", &ns, "link", "set", "cell0", "up"])?;
            // The observer link: host `obs0` <-> `ao<pid>-<n>-<i>` in the test's namespace.
            let root_if = format!("ao{pid}-{n}-{i:x}");
            ip(&[
                "link", "add", "obs0", "netns", &ns, "type", "veth", "peer", "name", &root_if,
            ])?;
            hosts.root_links.push(root_if.clone());
            let base = 16 * (i as u32 + 1);
            let observer_addr = format!("10.78.{net}.{}", base + 1);
            let observer_link_addr = format!("10.78.{net}.{}", base + 2);
            ip(&[
                "addr",
                "add",
                &format!("{observer_addr}/28"),
                "dev",
                &root_if,
            ])?;
            ip(&["link", "set", &root_if, "up"])?;
            ip(&[
                "-n",
                &ns,
                "addr",
                "add",
                &format!("{observer_link_addr}/28"),
                "dev",
                "obs0",
            ])?;
            ip(&["-n", &ns, "link", "set", "obs0", "up"])?;
            hosts.hosts.push(Host {
                name: name.to_string(),
                ns,
                addr,
                observer_link_addr,
                observer_addr,
                switch_port: port,
            });
        }
        Ok(hosts)
    }

    /// The host named `name`.
    pub fn host(&self, name: &str) -> Option<&Host> {
        self.hosts.iter().find(|h| h.name == name)
    }

    fn switch_port(&self, name: &str) -> Result<String, IpError> {
        self.host(name)
            .map(|h| h.switch_port.clone())
            .ok_or_else(|| IpError {
                args: Vec::new(),
                detail: format!("no host {name}"),
            })
    }

    /// Every host, in the order given to [`Hosts::new`].
    pub fn hosts(&self) -> &[Host] {
        &self.hosts
    }

    /// Cuts `name`'s cable to the switch (its switch port goes down): it can no longer reach
    /// any other host, only the observer.
    pub fn cut(&self, name: &str) -> Result<(), IpError> {
        let port = self.switch_port(name)?;
        ip(&["-n", &self.switch, "link", "set", &port, "down"]).map(|_| ())
    }

    /// Plugs `name`'s cable back in.
    pub fn restore(&self, name: &str) -> Result<(), IpError> {
        let port = self.switch_port(name)?;
        ip(&["-n", &self.switch, "link", "set", &port, "up"]).map(|_| ())
    }

    /// Whether `name`'s switch port is up.
    pub fn is_connected(&self, name: &str) -> bool {
        self.switch_port(name).is_ok_and(|port| {
            ip(&["-n", &self.switch, "-o", "link", "show", &port])
                .is_ok_and(|s| s.contains("state UP"))
        })
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a link deletes its peer at once; a deleted namespace's links go later, in
        // the kernel's own time, and their addresses would linger in the test's namespace.
        for link in &self.root_links {
            let _ = ip(&["link", "delete", link]);
        }
        for ns in self.namespaces.iter().rev() {
            remove_namespace(ns);
        }
    }
}
