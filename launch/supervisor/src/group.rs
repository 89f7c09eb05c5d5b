//! A group of supervised processes (the agents of one launch or bench).

use std::process::{Command, ExitStatus};
use std::time::{Duration, Instant};

use crate::{AgentProcess, Options, SupervisorError};

/// Several [`AgentProcess`]es, in the order they were started, waited for with one deadline.
/// Dropping the group kills and reaps every member still running.
#[derive(Debug, Default)]
pub struct Supervisor {
    processes: Vec<AgentProcess>,
}

impl Supervisor {
    /// An empty group.
    pub fn new() -> Supervisor {
        Supervisor::default()
    }

    /// Starts `cmd` as `name` with `options` and adds it to the group.
    pub fn spawn(
        &mut self,
        name: impl Into<String>,
        cmd: Command,
        options: &Options,
    ) -> Result<&mut AgentProcess, SupervisorError> {
        let p = AgentProcess::spawn_with(name, cmd, options)?;
        self.processes.push(p);
        let last = self.processes.len() - 1;
        Ok(&mut self.processes[last])
    }

    /// Adds a process started elsewhere.
    pub fn push(&mut self, process: AgentProcess) {
        self.processes.push(process);
    }

    /// How many processes the group has.
    pub fn len(&self) -> usize {
        self.processes.len()
    }

    /// Whether the group has none.
    pub fn is_empty(&self) -> bool {
        self.processes.is_empty()
    }

    /// The processes, in start order.
    pub fn iter(&self) -> std::slice::Iter<'_, AgentProcess> {
        self.processes.iter()
    }

    /// The processes, in start order, mutably.
    pub fn iter_mut(&mut self) -> std::slice::IterMut<'_, AgentProcess> {
        self.processes.iter_mut()
    }

    /// The process named `name` (the first, if several share it).
    pub fn get(&self, name: &str) -> Option<&AgentProcess> {
        self.processes.iter().find(|p| p.name() == name)
    }

    /// Reaps every member that has exited, without blocking; returns how many still run.
    pub fn running(&mut self) -> Result<usize, SupervisorError> {
        let mut n = 0;
        for p in &mut self.processes {
            if p.is_running()? {
                n += 1;
            }
        }
        Ok(n)
    }

    /// Reaps every member that has exited and returns the first (in start order) that exited
    /// unsuccessfully, with its status.
    pub fn first_failure(&mut self) -> Result<Option<(&str, ExitStatus)>, SupervisorError> {
        self.running()?;
        Ok(self
            .processes
            .iter()
            .find_map(|p| p.status().filter(|s| !s.success()).map(|s| (p.name(), s))))
    }

    /// Waits at most `timeout` for every member to exit; kills and reaps those still running
    /// then. Returns the names of the killed ones (empty if all exited by themselves).
    pub fn wait_all(&mut self, timeout: Duration) -> Result<Vec<String>, SupervisorError> {
        let deadline = Instant::now() + timeout;
        let mut killed = Vec::new();
        for p in &mut self.processes {
            match p.wait_until(deadline) {
                Ok(_) => {}
                Err(SupervisorError::Timeout { name, .. }) => killed.push(name),
                Err(e) => return Err(e),
            }
        }
        Ok(killed)
    }

    /// Kills and reaps every member still running.
    pub fn kill_all(&mut self) -> Result<(), SupervisorError> {
        for p in &mut self.processes {
            p.kill()?;
        }
        Ok(())
    }

    /// The processes, out of the group.
    pub fn into_vec(self) -> Vec<AgentProcess> {
        self.processes
    }
}

impl<'a> IntoIterator for &'a Supervisor {
    type Item = &'a AgentProcess;
    type IntoIter = std::slice::Iter<'a, AgentProcess>;

    fn into_iter(self) -> Self::IntoIter {
        self.processes.iter()
    }
}
