//! The URScript control program the driver sends to the controller's script port, and the
//! parser the emulator reads it back with.
//!
//! URScript reference (the URScript Programming Language manual, e-Series / CB3):
//! - `servoj(q, a, v, t, lookahead_time, gain)`: servo to joint positions `q` (rad); `a` and
//!   `v` are unused; blocks for `t` s (one update period); `lookahead_time` in [0.03, 0.2] s
//!   smooths the trajectory; `gain` in [100, 2000] is the proportional gain.
//! - `stopj(a)`: decelerate the joints to rest at `a` rad/s².
//! - `rtde_set_watchdog(variable_name, min_frequency, action)`: when the RTDE input
//!   `variable_name` is not updated at least `min_frequency` times per second, `action`
//!   (`"ignore"`, `"pause"`, `"stop"`) is taken; `"stop"` stops the program.
//! - `read_input_integer_register(n)`, `read_input_float_register(n)`: the RTDE input
//!   registers `input_int_register_<n>` / `input_double_register_<n>`.
//! - `write_output_integer_register(n, v)`: sets `output_int_register_<n>`.
//! - `sync()`: waits for the next control cycle.
//!
//! Registers: the program uses the eight from [`ServoProgram::base`] on (24 by default, the
//! upper half of the general-purpose registers 0..47, which ur_rtde also uses with
//! `use_upper_range_registers`; 0..23 stay free for fieldbuses and other clients):
//!
//! | register | written by | meaning |
//! |---|---|---|
//! | `input_int_register_<base>` | driver | a counter incremented with every package: the watchdog's variable |
//! | `input_int_register_<base+1>` | driver | mode: 0 wait, 1 `servoj` to the joints, 2 `stopj` and end |
//! | `input_double_register_<base>..<base+5>` | driver | the joints, rad |
//! | `output_int_register_<base>` | script | the session token while it runs, minus the token once it ended |

use std::fmt::Write as _;

/// First register the driver's program uses by default.
pub const DEFAULT_BASE: u32 = 24;

/// Default watchdog rate, Hz: the program stops when the agent sends no package for 0.1 s.
pub const DEFAULT_WATCHDOG_HZ: f64 = 10.0;

/// Default `stopj` deceleration, rad/s².
pub const DEFAULT_DECELERATION: f64 = 2.0;

/// Mode register value: wait (`sync()`), no motion.
pub const MODE_WAIT: i32 = 0;
/// Mode register value: `servoj` to the joint registers.
pub const MODE_SERVO: i32 = 1;
/// Mode register value: `stopj` and end the program.
pub const MODE_STOP: i32 = 2;

/// The program's name in its `def` line.
pub const PROGRAM_NAME: &str = "armada_servo";

/// What is wrong with a program text the emulator was sent.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScriptError {
    /// Not `def armada_servo():` … `end`.
    #[error("not armada's servo program (no `def {PROGRAM_NAME}():` … `end`)")]
    NotArmada,
    /// A statement the program must have is missing.
    #[error("the program has no `{0}(…)`")]
    Missing(&'static str),
    /// A statement's arguments do not parse.
    #[error("`{call}(…)`: argument {index} `{text}` is not what it should be")]
    BadArgument {
        /// The function.
        call: &'static str,
        /// 0-based argument.
        index: usize,
        /// The argument as written.
        text: String,
    },
    /// Settings outside what the controller takes.
    #[error("{what} {value} is outside [{lo}, {hi}]")]
    OutOfRange {
        /// The setting.
        what: &'static str,
        /// Its value.
        value: f64,
        /// Lowest allowed.
        lo: f64,
        /// Highest allowed.
        hi: f64,
    },
}

/// armada's servo program: its registers and `servoj`/`stopj`/watchdog settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoProgram {
    /// The first register (see the module's table); 0..=40 so all eight exist.
    pub base: u32,
    /// The session token the program writes to `output_int_register_<base>` (≠ 0).
    pub token: i32,
    /// `servoj`'s `t`: one update period, s.
    pub period: f64,
    /// `servoj`'s `lookahead_time`, s.
    pub lookahead: f64,
    /// `servoj`'s `gain`.
    pub gain: f64,
    /// `rtde_set_watchdog`'s `min_frequency` on the counter register, Hz.
    pub watchdog_hz: f64,
    /// `stopj`'s deceleration, rad/s².
    pub deceleration: f64,
}

impl ServoProgram {
    /// The program for `frequency` Hz updates with `servoj`'s `lookahead` and `gain`, the
    /// default registers, watchdog and deceleration.
    pub fn new(token: i32, frequency: f64, lookahead: f64, gain: f64) -> ServoProgram {
        ServoProgram {
            base: DEFAULT_BASE,
            token,
            period: 1.0 / frequency,
            lookahead,
            gain,
            watchdog_hz: DEFAULT_WATCHDOG_HZ,
            deceleration: DEFAULT_DECELERATION,
        }
    }

    /// `input_int_register_<n>` counting the packages (the watchdog's variable).
    pub fn counter_register(&self) -> u32 {
        self.base
    }

    /// `input_int_register_<n>` holding the mode.
    pub fn mode_register(&self) -> u32 {
        self.base + 1
    }

    /// `input_double_register_<n>` holding joint `j` (0..6).
    pub fn joint_register(&self, j: u32) -> u32 {
        self.base + j
    }

    /// `output_int_register_<n>` holding the program's state.
    pub fn state_register(&self) -> u32 {
        self.base
    }

    /// The URScript text, ending with a newline.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let b = self.base;
        let q: Vec<String> = (0..6)
            .map(|j| format!("read_input_float_register({})", self.joint_register(j)))
            .collect();
        // Writing into a String cannot fail.
        let _ = write!(
            s,
            "def {PROGRAM_NAME}():\n\
             \x20 # armada's servo program (docs/DRIVERS.md): input_int_register_{b} counts the\n\
             \x20 # agent's packages, input_int_register_{m} is the mode (0 wait, 1 servoj, 2 stopj),\n\
             \x20 # input_double_register_{b}..{q5} the joints (rad); output_int_register_{b} is the\n\
             \x20 # session token while the program runs and minus it once it ended.\n\
             \x20 rtde_set_watchdog(\"input_int_register_{b}\", {wd:?}, \"stop\")\n\
             \x20 write_output_integer_register({b}, {token})\n\
             \x20 mode = read_input_integer_register({m})\n\
             \x20 while mode != {stop}:\n\
             \x20   if mode == {servo}:\n\
             \x20     q = [{q}]\n\
             \x20     servoj(q, 0, 0, {t:?}, {la:?}, {g:?})\n\
             \x20   else:\n\
             \x20     sync()\n\
             \x20   end\n\
             \x20   mode = read_input_integer_register({m})\n\
             \x20 end\n\
             \x20 stopj({a:?})\n\
             \x20 write_output_integer_register({b}, {neg})\n\
             end\n",
            m = self.mode_register(),
            q5 = self.joint_register(5),
            wd = self.watchdog_hz,
            token = self.token,
            neg = -i64::from(self.token),
            stop = MODE_STOP,
            servo = MODE_SERVO,
            q = q.join(", "),
            t = self.period,
            la = self.lookahead,
            g = self.gain,
            a = self.deceleration,
        );
        s
    }

    /// Reads armada's program back from its text (what the emulator "runs"). Anything else is
    /// [`ScriptError::NotArmada`]: an emulator cannot run arbitrary URScript.
    pub fn parse(text: &str) -> Result<ServoProgram, ScriptError> {
        let lines: Vec<&str> = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        if lines.first() != Some(&format!("def {PROGRAM_NAME}():").as_str())
            || lines.last() != Some(&"end")
        {
            return Err(ScriptError::NotArmada);
        }
        let watchdog = args(&lines, "rtde_set_watchdog")?;
        let state = args(&lines, "write_output_integer_register")?;
        let servoj = args(&lines, "servoj")?;
        let stopj = args(&lines, "stopj")?;
        let mode = args(&lines, "mode = read_input_integer_register")?;
        let wd_var = arg(&watchdog, 0, "rtde_set_watchdog")?;
        let base: u32 = wd_var
            .trim_matches('"')
            .strip_prefix("input_int_register_")
            .and_then(|n| n.parse().ok())
            .ok_or_else(|| bad("rtde_set_watchdog", 0, wd_var))?;
        if arg(&watchdog, 2, "rtde_set_watchdog")? != "\"stop\"" {
            return Err(bad(
                "rtde_set_watchdog",
                2,
                arg(&watchdog, 2, "rtde_set_watchdog")?,
            ));
        }
        let p = ServoProgram {
            base,
            token: num(&state, 1, "write_output_integer_register")? as i32,
            period: num(&servoj, 3, "servoj")?,
            lookahead: num(&servoj, 4, "servoj")?,
            gain: num(&servoj, 5, "servoj")?,
            watchdog_hz: num(&watchdog, 1, "rtde_set_watchdog")?,
            deceleration: num(&stopj, 0, "stopj")?,
        };
        let registers_match = num(&state, 0, "write_output_integer_register")? == f64::from(base)
            && num(&mode, 0, "read_input_integer_register")? == f64::from(p.mode_register());
        if !registers_match {
            return Err(ScriptError::NotArmada);
        }
        let check = |what, value: f64, lo: f64, hi: f64| {
            if value.is_finite() && (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(ScriptError::OutOfRange {
                    what,
                    value,
                    lo,
                    hi,
                })
            }
        };
        check("servoj lookahead_time", p.lookahead, 0.03, 0.2)?;
        check("servoj gain", p.gain, 100.0, 2000.0)?;
        check("servoj t", p.period, 0.002, 1.0)?;
        check("watchdog min_frequency", p.watchdog_hz, 0.1, 1000.0)?;
        check("stopj deceleration", p.deceleration, 0.01, 100.0)?;
        check("first register", f64::from(base), 0.0, 40.0)?;
        Ok(p)
    }
}

fn bad(call: &'static str, index: usize, text: &str) -> ScriptError {
    ScriptError::BadArgument {
        call,
        index,
        text: text.to_string(),
    }
}

/// The comma-separated arguments of the first line calling `call`.
fn args<'a>(lines: &[&'a str], call: &'static str) -> Result<Vec<&'a str>, ScriptError> {
    let open = format!("{call}(");
    let line = lines
        .iter()
        .find(|l| l.starts_with(&open))
        .ok_or(ScriptError::Missing(call))?;
    let inner = line[open.len()..]
        .strip_suffix(')')
        .ok_or(ScriptError::Missing(call))?;
    Ok(inner.split(',').map(str::trim).collect())
}

fn arg<'a>(a: &[&'a str], i: usize, call: &'static str) -> Result<&'a str, ScriptError> {
    a.get(i).copied().ok_or_else(|| bad(call, i, ""))
}

fn num(a: &[&str], i: usize, call: &'static str) -> Result<f64, ScriptError> {
    let t = arg(a, i, call)?;
    t.parse::<f64>().map_err(|_| bad(call, i, t))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_program_text_carries_the_cell_s_servoj_settings_and_the_watchdog() {
        let p = ServoProgram::new(4242, 500.0, 0.1, 300.0);
        let text = p.text();
        assert!(text.starts_with("def armada_servo():\n"), "{text}");
        assert!(text.ends_with("\nend\n"), "{text}");
        for line in [
            "rtde_set_watchdog(\"input_int_register_24\", 10.0, \"stop\")",
            "write_output_integer_register(24, 4242)",
            "mode = read_input_integer_register(25)",
            "while mode != 2:",
            "q = [read_input_float_register(24), read_input_float_register(25), \
             read_input_float_register(26), read_input_float_register(27), \
             read_input_float_register(28), read_input_float_register(29)]",
            "servoj(q, 0, 0, 0.002, 0.1, 300.0)",
            "sync()",
            "stopj(2.0)",
            "write_output_integer_register(24, -4242)",
        ] {
            assert!(
                text.lines().any(|l| l.trim() == line),
                "no `{line}` in\n{text}"
            );
        }
        // Every block opened is closed: `def`, `while` and `if` each end with `end`.
        let opened = text
            .lines()
            .filter(|l| {
                let l = l.trim();
                l.starts_with("def ") || l.starts_with("while ") || l.starts_with("if ")
            })
            .count();
        let closed = text.lines().filter(|l| l.trim() == "end").count();
        assert_eq!(opened, closed, "{text}");
    }

    #[test]
    fn the_emulator_reads_back_what_the_driver_wrote_and_nothing_else() {
        let mut p = ServoProgram::new(7, 125.0, 0.03, 2000.0);
        p.base = 30;
        assert_eq!(ServoProgram::parse(&p.text()).unwrap(), p);
        assert_eq!(
            ServoProgram::parse("def other():\n  movej([0,0,0,0,0,0])\nend\n"),
            Err(ScriptError::NotArmada)
        );
        let bad_gain = p.text().replace("2000.0)", "5000.0)");
        assert!(matches!(
            ServoProgram::parse(&bad_gain),
            Err(ScriptError::OutOfRange {
                what: "servoj gain",
                ..
            })
        ));
        let no_stopj = p.text().replace("stopj(2.0)", "halt");
        assert_eq!(
            ServoProgram::parse(&no_stopj),
            Err(ScriptError::Missing("stopj"))
        );
    }
}
