//! [`RtdeSession`]: the client side of one RTDE connection after the handshake, without
//! sockets or threads. It takes each data package the controller sent, checks and records the
//! robot's state, and writes the input data package to answer with.
//! [`RtdeDriver`](super::RtdeDriver)'s receive thread runs it; the benches time it.

use super::proto::{DataType, ProtoError, Recipe, Value};
use super::script::{MODE_SERVO, MODE_STOP, ServoProgram};
use super::variables::{robot_mode, runtime_state, safety_mode};
use crate::clock::{add_seconds, seconds_between};
use crate::drivers::JointState;
use crate::drivers::plan::Plan;

/// Joints of a UR arm.
pub const DOF: usize = 6;

/// Why a data package was not taken as the robot's state (it is counted and not answered).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Rejected {
    /// Not a data package of the output recipe (another recipe id, a wrong length).
    #[error("{0}")]
    Proto(#[from] ProtoError),
    /// A measured joint is NaN or infinite.
    #[error("actual_q[{0}] is not finite")]
    NonFinite(usize),
}

/// The controller's states as the newest data package reported them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobotStatus {
    /// `robot_mode`.
    pub robot_mode: i32,
    /// `safety_mode`.
    pub safety_mode: i32,
    /// `runtime_state`.
    pub runtime_state: u32,
    /// The program's state register, `output_int_register_<base>`.
    pub script_state: i32,
}

impl RobotStatus {
    /// `None` when the robot follows the servo program (`robot_mode` RUNNING, `safety_mode`
    /// NORMAL or REDUCED, `runtime_state` PLAYING, the state register holding `program`'s
    /// token), else the reasons, the robot's first.
    pub fn not_ready(&self, program: &ServoProgram) -> Option<String> {
        let mut why = Vec::new();
        if self.robot_mode != robot_mode::RUNNING {
            why.push(format!(
                "robot mode {} (robot_mode {})",
                robot_mode::name(self.robot_mode),
                self.robot_mode
            ));
        }
        if !matches!(self.safety_mode, safety_mode::NORMAL | safety_mode::REDUCED) {
            why.push(format!(
                "{} (safety_mode {})",
                safety_mode::describe(self.safety_mode),
                self.safety_mode
            ));
        }
        if self.runtime_state != runtime_state::PLAYING {
            why.push(format!(
                "control script not running (runtime_state {} {})",
                self.runtime_state,
                runtime_state::name(self.runtime_state)
            ));
        }
        let reg = program.state_register();
        if self.script_state == program.token.wrapping_neg() {
            why.push(format!(
                "control script ended (output_int_register_{reg} = {})",
                self.script_state
            ));
        } else if self.script_state != program.token {
            why.push(format!(
                "control script not started (output_int_register_{reg} = {}, its token is {})",
                self.script_state, program.token
            ));
        }
        (!why.is_empty()).then(|| why.join(", "))
    }
}

/// The outputs the driver asks for, in the order [`RtdeSession`] reads them.
pub fn output_names(program: &ServoProgram) -> Vec<String> {
    vec![
        "timestamp".into(),
        "actual_q".into(),
        "actual_qd".into(),
        "robot_mode".into(),
        "safety_mode".into(),
        "runtime_state".into(),
        format!("output_int_register_{}", program.state_register()),
    ]
}

/// The inputs the driver writes, in the order [`RtdeSession`] writes them.
pub fn input_names(program: &ServoProgram) -> Vec<String> {
    let mut v = vec![
        format!("input_int_register_{}", program.counter_register()),
        format!("input_int_register_{}", program.mode_register()),
    ];
    v.extend(
        (0..DOF as u32).map(|j| format!("input_double_register_{}", program.joint_register(j))),
    );
    v
}

const OUTPUT_TYPES: [DataType; 7] = [
    DataType::Double,
    DataType::Vector6d,
    DataType::Vector6d,
    DataType::Int32,
    DataType::Int32,
    DataType::Uint32,
    DataType::Int32,
];

/// After [`RtdeSession::stop`]: when it began (ns), how long each phase lasts (s) and the
/// joints held.
#[derive(Debug, Clone)]
struct Stopping {
    at: u64,
    hold: f64,
    q: Vec<f64>,
}

/// The client side of one RTDE session: the recipes, the agent's stamped plan, the robot's
/// newest state.
///
/// Time: the measured state is stamped with the package's receive time (the caller's clock,
/// the agent's `CLOCK_REALTIME`). The controller's `timestamp` is its uptime, so only its
/// differences are used (the measured update period). The answer to a package is the plan
/// sampled at receive time + one update period (the controller's `servoj` takes it at its next
/// cycle), interpolated between the bracketing commands and never extrapolated past the newest;
/// before the first command it holds the first measured joints.
#[derive(Debug)]
pub struct RtdeSession {
    program: ServoProgram,
    output: Recipe,
    input: Recipe,
    plan: Plan,
    measured: Option<JointState>,
    status: Option<RobotStatus>,
    initial: Option<Vec<f64>>,
    stopping: Option<Stopping>,
    counter: i32,
    last_timestamp: Option<f64>,
    period: f64,
    values: Vec<Value>,
    inputs: Vec<Value>,
    q: Vec<f64>,
    qd: Vec<f64>,
}

impl RtdeSession {
    /// A session running `program` over the recipes the controller accepted. Recipes other
    /// than [`output_names`] / [`input_names`] with their types are refused.
    pub fn new(
        program: ServoProgram,
        output: Recipe,
        input: Recipe,
    ) -> Result<RtdeSession, ProtoError> {
        let names_match = |r: &Recipe, names: &[String]| {
            r.fields.len() == names.len() && r.fields.iter().zip(names).all(|((n, _), m)| n == m)
        };
        let outs = output_names(&program);
        if !names_match(&output, &outs)
            || output
                .fields
                .iter()
                .zip(OUTPUT_TYPES)
                .any(|((_, t), u)| *t != u)
        {
            return Err(ProtoError::FieldCount {
                asked: outs.len(),
                got: output.fields.len(),
            });
        }
        let ins = input_names(&program);
        let in_types = |i: usize| {
            if i < 2 {
                DataType::Int32
            } else {
                DataType::Double
            }
        };
        if !names_match(&input, &ins)
            || input
                .fields
                .iter()
                .enumerate()
                .any(|(i, (_, t))| *t != in_types(i))
        {
            return Err(ProtoError::FieldCount {
                asked: ins.len(),
                got: input.fields.len(),
            });
        }
        Ok(RtdeSession {
            period: program.period,
            program,
            output,
            input,
            plan: Plan::new(),
            measured: None,
            status: None,
            initial: None,
            stopping: None,
            counter: 0,
            last_timestamp: None,
            values: Vec::with_capacity(OUTPUT_TYPES.len()),
            inputs: Vec::with_capacity(2 + DOF),
            q: Vec::with_capacity(DOF),
            qd: Vec::with_capacity(DOF),
        })
    }

    /// The program the session drives.
    pub fn program(&self) -> &ServoProgram {
        &self.program
    }

    /// The output recipe's id (the first byte of the controller's data packages).
    pub fn output_recipe(&self) -> u8 {
        self.output.id
    }

    /// The update period measured from the controller's `timestamp`s, s (the program's until
    /// two packages came).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The newest measured state (rad, rad/s, stamped with its receive time).
    pub fn measured(&self) -> Option<&JointState> {
        self.measured.as_ref()
    }

    /// The controller's states from the newest package.
    pub fn status(&self) -> Option<RobotStatus> {
        self.status
    }

    /// The reasons the robot cannot follow, `None` when it can or no package came yet.
    pub fn not_ready(&self) -> Option<String> {
        self.status.and_then(|s| s.not_ready(&self.program))
    }

    /// Adds a stamped command (rad, ns since the Unix epoch); see [`Plan::push`].
    pub fn command(&mut self, positions: &[f64], at: u64) {
        self.plan.push(at, positions);
    }

    /// From `now` (ns) on, answers hold the plan's joints at `now` in servo mode for `hold` s,
    /// then ask the program to `stopj` and end for another `hold` s, then stop.
    pub fn stop(&mut self, now: u64, hold: f64) {
        let q = self.plan.positions_at_or(
            now,
            [
                self.initial.as_deref(),
                self.measured.as_ref().map(|m| m.positions.as_slice()),
            ],
        );
        self.stopping = Some(Stopping { at: now, hold, q });
    }

    /// Takes one data package payload (recipe id first) received at `rx` (ns since the Unix
    /// epoch). On success the robot's state is recorded and `out` holds the framed input
    /// package to send back (empty once the stop is over).
    pub fn handle(&mut self, payload: &[u8], rx: u64, out: &mut Vec<u8>) -> Result<(), Rejected> {
        out.clear();
        self.output.decode_package(payload, &mut self.values)?;
        let (Some(timestamp), Some(q), Some(qd)) = (
            self.values[0].as_f64(),
            self.values[1].as_vector6d().copied(),
            self.values[2].as_vector6d().copied(),
        ) else {
            // The recipe's types were checked in `new`.
            return Err(Rejected::Proto(ProtoError::WrongValue {
                index: 0,
                expected: "DOUBLE",
            }));
        };
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(Rejected::NonFinite(i));
        }
        let int = |v: &Value| v.as_i64().unwrap_or(-1);
        self.status = Some(RobotStatus {
            robot_mode: int(&self.values[3]) as i32,
            safety_mode: int(&self.values[4]) as i32,
            runtime_state: int(&self.values[5]) as u32,
            script_state: int(&self.values[6]) as i32,
        });
        if let Some(last) = self.last_timestamp {
            let dt = timestamp - last;
            if dt > 0.0 && dt < 0.1 {
                self.period += 0.2 * (dt.clamp(1e-3, 0.05) - self.period);
            }
        }
        self.last_timestamp = Some(timestamp);
        if self.initial.is_none() {
            self.initial = Some(q.to_vec());
        }
        let velocities = qd
            .iter()
            .map(|v| if v.is_finite() { *v } else { 0.0 })
            .collect();
        self.measured = Some(JointState {
            positions: q.to_vec(),
            velocities,
            stamp: rx,
        });
        self.answer(rx, out);
        Ok(())
    }

    /// Writes the input package for the controller's next cycle into `out`.
    fn answer(&mut self, rx: u64, out: &mut Vec<u8>) {
        self.q.clear();
        self.qd.clear();
        let mut mode = MODE_SERVO;
        match &self.stopping {
            Some(s) => {
                let since = seconds_between(s.at, rx);
                if since > 2.0 * s.hold {
                    return;
                }
                if since > s.hold {
                    mode = MODE_STOP;
                }
                let hold = if s.q.is_empty() {
                    self.initial.as_deref().unwrap_or(&[])
                } else {
                    &s.q
                };
                self.q.extend_from_slice(hold);
            }
            None => {
                let t = add_seconds(rx, self.program.period);
                if !self.plan.sample_into(t, &mut self.q, &mut self.qd) {
                    self.q
                        .extend_from_slice(self.initial.as_deref().unwrap_or(&[]));
                }
                self.plan.prune(t);
            }
        }
        self.q.resize(DOF, 0.0);
        self.counter = self.counter.wrapping_add(1);
        self.inputs.clear();
        self.inputs.push(Value::Int32(self.counter));
        self.inputs.push(Value::Int32(mode));
        self.inputs.extend(self.q.iter().map(|v| Value::Double(*v)));
        // The values follow the recipe checked in `new`: encoding cannot fail.
        if self.input.encode_package(&self.inputs, out).is_err() {
            out.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::super::proto::split;
    use super::*;

    const S: u64 = 1_000_000_000;
    const T0: u64 = 1_800_000_000 * S;

    fn recipe(id: u8, names: &[String], types: &[DataType]) -> Recipe {
        Recipe {
            id,
            fields: names.iter().cloned().zip(types.iter().copied()).collect(),
        }
    }

    fn session() -> RtdeSession {
        let p = ServoProgram::new(99, 500.0, 0.1, 300.0);
        let mut in_types = vec![DataType::Int32; 2];
        in_types.extend([DataType::Double; 6]);
        RtdeSession::new(
            p.clone(),
            recipe(1, &output_names(&p), &OUTPUT_TYPES),
            recipe(2, &input_names(&p), &in_types),
        )
        .unwrap()
    }

    fn package(s: &RtdeSession, t: f64, q: [f64; 6], status: RobotStatus) -> Vec<u8> {
        let mut out = Vec::new();
        s.output
            .encode_package(
                &[
                    Value::Double(t),
                    Value::Vector6d(q),
                    Value::Vector6d([0.5; 6]),
                    Value::Int32(status.robot_mode),
                    Value::Int32(status.safety_mode),
                    Value::Uint32(status.runtime_state),
                    Value::Int32(status.script_state),
                ],
                &mut out,
            )
            .unwrap();
        out[3..].to_vec()
    }

    const RUNNING: RobotStatus = RobotStatus {
        robot_mode: 7,
        safety_mode: 1,
        runtime_state: 2,
        script_state: 99,
    };

    /// The answer's (counter, mode, joints).
    fn answer(s: &mut RtdeSession, t: f64, rx: u64) -> (i32, i32, Vec<f64>) {
        let p = package(s, t, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], RUNNING);
        let mut out = Vec::new();
        s.handle(&p, rx, &mut out).unwrap();
        let (_, payload) = split(&out).unwrap();
        let mut v = Vec::new();
        s.input.decode_package(payload, &mut v).unwrap();
        let i = |x: &Value| x.as_i64().unwrap() as i32;
        (
            i(&v[0]),
            i(&v[1]),
            v[2..].iter().map(|x| x.as_f64().unwrap()).collect(),
        )
    }

    #[test]
    fn before_any_command_it_holds_the_first_measured_joints_then_samples_one_period_ahead() {
        let mut s = session();
        let first = answer(&mut s, 10.0, T0);
        assert_eq!(first, (1, MODE_SERVO, vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]));
        let m = s.measured().unwrap();
        assert_eq!((m.stamp, m.velocities[0]), (T0, 0.5));
        // Commands 0 → 1 rad on joint 1 over 1 s: the answer at rx is the plan at rx + 2 ms.
        s.command(&[0.0; 6], T0);
        s.command(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], T0 + S);
        let (c, _, q) = answer(&mut s, 10.002, T0 + S / 2);
        assert_eq!(c, 2);
        assert!((q[0] - 0.502).abs() < 1e-9, "{q:?}");
        // Past the newest command: held, never extrapolated.
        let (_, _, q) = answer(&mut s, 10.004, T0 + 3 * S);
        assert_eq!(q[0], 1.0);
        assert!((s.period() - 0.002).abs() < 1e-6);
    }

    #[test]
    fn stop_holds_then_asks_for_stopj_then_goes_quiet() {
        let mut s = session();
        s.command(&[0.0; 6], T0);
        s.command(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], T0 + S);
        s.stop(T0 + S / 4, 0.1);
        let (_, mode, q) = answer(&mut s, 1.0, T0 + S / 4 + S / 20);
        assert_eq!((mode, q[0]), (MODE_SERVO, 0.25));
        let (_, mode, q) = answer(&mut s, 1.002, T0 + S / 4 + S / 7);
        assert_eq!((mode, q[0]), (MODE_STOP, 0.25));
        let p = package(&s, 1.004, [0.0; 6], RUNNING);
        let mut out = vec![1];
        s.handle(&p, T0 + S, &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn not_ready_names_the_robot_s_reasons() {
        let p = ServoProgram::new(99, 500.0, 0.1, 300.0);
        assert_eq!(RUNNING.not_ready(&p), None);
        let reduced = RobotStatus {
            safety_mode: 2,
            ..RUNNING
        };
        assert_eq!(reduced.not_ready(&p), None);
        let protective = RobotStatus {
            safety_mode: 3,
            runtime_state: 1,
            ..RUNNING
        };
        assert_eq!(
            protective.not_ready(&p).unwrap(),
            "protective stop (safety_mode 3), control script not running (runtime_state 1 STOPPED)"
        );
        let off = RobotStatus {
            robot_mode: 3,
            safety_mode: 7,
            ..RUNNING
        };
        assert_eq!(
            off.not_ready(&p).unwrap(),
            "robot mode POWER_OFF (robot_mode 3), robot emergency stop (safety_mode 7)"
        );
        let safeguard = RobotStatus {
            safety_mode: 5,
            ..RUNNING
        };
        assert!(
            safeguard
                .not_ready(&p)
                .unwrap()
                .starts_with("safeguard stop")
        );
        let stale = RobotStatus {
            script_state: 12,
            ..RUNNING
        };
        assert!(
            stale
                .not_ready(&p)
                .unwrap()
                .contains("control script not started")
        );
        let ended = RobotStatus {
            script_state: -99,
            ..RUNNING
        };
        assert!(
            ended
                .not_ready(&p)
                .unwrap()
                .contains("control script ended")
        );
    }

    #[test]
    fn garbage_and_other_recipes_are_rejected_and_not_answered() {
        let mut s = session();
        let mut out = vec![1, 2];
        let mut p = package(&s, 1.0, [0.0; 6], RUNNING);
        p[0] = 7;
        assert!(matches!(
            s.handle(&p, T0, &mut out),
            Err(Rejected::Proto(ProtoError::WrongRecipe {
                expected: 1,
                got: 7
            }))
        ));
        assert!(out.is_empty());
        assert!(s.handle(&[1, 2, 3], T0, &mut out).is_err());
        let nan = package(&s, 1.0, [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0], RUNNING);
        assert_eq!(s.handle(&nan, T0, &mut out), Err(Rejected::NonFinite(1)));
        assert!(s.measured().is_none());
    }
}
