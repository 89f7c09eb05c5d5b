//! `armada fk` and `armada ik`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use armada_kinematics::{Chain, IkSolver};
use nalgebra::Isometry3;

use super::parse;
use crate::cli::{ChainArgs, FkArgs, IkArgs};
use crate::exit::input;

fn load(args: &ChainArgs) -> anyhow::Result<Chain> {
    Ok(Chain::from_urdf_file(
        &args.urdf,
        args.base.as_deref(),
        args.tip.as_deref(),
    )?)
}

fn joints_for(chain: &Chain, text: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    let q = parse::numbers(text, what)?;
    if q.len() != chain.dof() {
        return Err(input(format!(
            "{what}: the chain {} → {} has {} joints, got {} values",
            chain.base_link(),
            chain.tip_link(),
            chain.dof(),
            q.len()
        )));
    }
    Ok(q)
}

/// `{"xyz":[x,y,z],"quat":[w,x,y,z]}` for a pose.
pub fn pose_json(p: &Isometry3<f64>) -> serde_json::Value {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    serde_json::json!({ "xyz": [t.x, t.y, t.z], "quat": [q.w, q.i, q.j, q.k] })
}

/// `armada fk`: prints the tip pose as one line of JSON.
pub fn fk(args: &FkArgs) -> anyhow::Result<()> {
    let chain = load(&args.chain)?;
    let q = joints_for(&chain, &args.joints, "--joints")?;
    let pose = chain.fk(&q)?;
    println!("{}", pose_json(&pose));
    Ok(())
}

/// `armada ik`: one pose → every solution as JSON; or a CSV of poses → a CSV of joints.
pub fn ik(args: &IkArgs) -> anyhow::Result<()> {
    let chain = load(&args.chain)?;
    let near = match &args.near {
        Some(text) => joints_for(&chain, text, "--near")?,
        None => vec![0.0; chain.dof()],
    };
    let solver = IkSolver::new(chain)?;
    match (&args.pose, &args.poses, &args.out) {
        (Some(text), _, _) => {
            let pose = parse::pose(text, "--pose")?;
            let solutions = solver.solve_all(&pose, Some(&near))?;
            println!("{}", serde_json::json!({ "solutions": solutions }));
            Ok(())
        }
        (None, Some(input_path), Some(out_path)) => ik_csv(&solver, input_path, out_path, &near),
        _ => Err(input("armada ik needs --pose, or --poses with --out")),
    }
}

/// Bytes of the input read at a time by `armada ik --poses` (memory stays flat in the file's
/// length).
const CHUNK: usize = 1 << 20;

/// Solves every pose of a CSV file (header line, then rows `x,y,z,qw,qx,qy,qz`), each near the
/// last good solution, and writes `ok,q1,...,qn` rows. The input is read in chunks of whole
/// lines and parsed in place, the output goes through one buffered writer, and nothing is
/// allocated per row; each joint value is written in the shortest form that parses back to the
/// same `f64`.
fn ik_csv(
    solver: &IkSolver,
    input_path: &Path,
    out_path: &Path,
    near: &[f64],
) -> anyhow::Result<()> {
    let unreadable =
        |e: &dyn std::fmt::Display| input(format!("cannot read {}: {e}", input_path.display()));
    let unwritable = |e: std::io::Error| input(format!("cannot write {}: {e}", out_path.display()));
    let mut file = std::fs::File::open(input_path).map_err(|e| unreadable(&e))?;
    let mut out = std::io::BufWriter::with_capacity(
        CHUNK,
        std::fs::File::create(out_path).map_err(unwritable)?,
    );
    let mut rows = Rows::new(solver, near, input_path);
    rows.header(&mut out).map_err(unwritable)?;
    let mut buf: Vec<u8> = Vec::with_capacity(2 * CHUNK);
    loop {
        let filled = buf.len();
        buf.resize(filled + CHUNK, 0);
        let got = match std::io::Read::read(&mut file, &mut buf[filled..]) {
            Ok(got) => got,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => 0,
            Err(e) => return Err(unreadable(&e)),
        };
        buf.truncate(filled + got);
        // Whole lines only, but all that is left at the end.
        let end = match (got, buf.iter().rposition(|&b| b == b'\n')) {
            (0, _) => buf.len(),
            (_, Some(i)) => i + 1,
            (_, None) => continue,
        };
        let text = std::str::from_utf8(&buf[..end]).map_err(|e| unreadable(&e))?;
        rows.take(text, &mut out, unwritable)?;
        buf.drain(..end);
        if got == 0 && buf.is_empty() {
            break;
        }
    }
    out.flush().map_err(unwritable)?;
    tracing::info!(rows = rows.rows, failed = rows.failed, "ik csv written");
    Ok(())
}

/// The state of `armada ik --poses` between lines.
struct Rows<'a> {
    solver: &'a IkSolver,
    path: &'a Path,
    /// The last good solution (the first row's seed: `--near`).
    prev: Vec<f64>,
    q: Vec<f64>,
    digits: ryu::Buffer,
    /// Lines read so far, the header included.
    line: usize,
    /// Rows solved or not.
    rows: usize,
    /// Rows not solved.
    failed: usize,
}

impl<'a> Rows<'a> {
    fn new(solver: &'a IkSolver, near: &[f64], path: &'a Path) -> Rows<'a> {
        Rows {
            solver,
            path,
            prev: near.to_vec(),
            q: vec![0.0; near.len()],
            digits: ryu::Buffer::new(),
            line: 0,
            rows: 0,
            failed: 0,
        }
    }

    /// `ok,q1,...,qn`.
    fn header(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        let mut header = String::from("ok");
        for i in 1..=self.solver.chain().dof() {
            let _ = write!(header, ",q{i}");
        }
        header.push('\n');
        out.write_all(header.as_bytes())
    }

    /// Solves the lines of `text` (whole lines; the file's first is its header) and writes a
    /// row for each; `unwritable` words a failed write.
    fn take(
        &mut self,
        text: &str,
        out: &mut impl std::io::Write,
        unwritable: impl Fn(std::io::Error) -> anyhow::Error,
    ) -> anyhow::Result<()> {
        for line in text.split_terminator('\n') {
            self.line += 1;
            let line = line.strip_suffix('\r').unwrap_or(line);
            if self.line == 1 || line.trim().is_empty() {
                continue;
            }
            let pose = match pose_row(line) {
                Some(pose) => pose,
                // Whatever the fast path does not take (other whitespace, a typed quaternion
                // to normalise, an error to word) goes the way of a single --pose.
                None => parse::pose(line, &format!("{} line {}", self.path.display(), self.line))?,
            };
            self.rows += 1;
            let ok = match self
                .solver
                .solve_near_into(&pose, &self.prev, None, &mut self.q)
            {
                Ok(()) => {
                    self.prev.copy_from_slice(&self.q);
                    true
                }
                Err(e) => {
                    tracing::info!(line = self.line, error = %e, "row not solved");
                    self.failed += 1;
                    false
                }
            };
            // A failed row repeats the last good joints (what a holding arm commands), ok = 0.
            out.write_all(if ok { b"1" } else { b"0" })
                .map_err(&unwritable)?;
            for v in &self.prev {
                out.write_all(b",").map_err(&unwritable)?;
                out.write_all(self.digits.format(*v).as_bytes())
                    .map_err(&unwritable)?;
            }
            out.write_all(b"\n").map_err(&unwritable)?;
        }
        Ok(())
    }
}

/// One CSV row `x,y,z,qw,qx,qy,qz` of plain numbers (ASCII blanks around them allowed) with a
/// quaternion within 1e-3 of unit norm (normalised, as [`parse::pose`] does), parsed in place;
/// `None` for anything else.
fn pose_row(line: &str) -> Option<Isometry3<f64>> {
    let mut v = [0.0f64; 7];
    let bytes = line.as_bytes();
    let mut start = 0;
    for (k, slot) in v.iter_mut().enumerate() {
        // ',' is ASCII, so every cut below is at a char boundary.
        let end = if k == 6 {
            bytes.len()
        } else {
            start + bytes.get(start..)?.iter().position(|&b| b == b',')?
        };
        *slot = line
            .get(start..end)?
            .trim_ascii()
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite())?;
        start = end + 1;
    }
    let [x, y, z, qw, qx, qy, qz] = v;
    let quat = nalgebra::Quaternion::new(qw, qx, qy, qz);
    if (quat.norm() - 1.0).abs() > 1e-3 {
        return None;
    }
    Some(Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::from_quaternion(quat),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The IRB 2600 and `n` poses from FK of seeded random in-limit joints, as CSV text
    /// (written the way `{}` writes them, so the poses parse back exactly).
    fn irb2600_poses(n: usize) -> (IkSolver, String) {
        let urdf =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../agents/robots/abb_irb2600_12_165.urdf");
        let chain = Chain::from_urdf_file(&urdf, None, None).unwrap();
        let limits: Vec<(f64, f64)> = chain
            .joints()
            .iter()
            .map(|j| (j.limits.lower, j.limits.upper))
            .collect();
        let mut text = String::from("x,y,z,qw,qx,qy,qz\n");
        // A 64-bit LCG (Knuth's MMIX constants): seeded, no dependency.
        let mut state: u64 = 11;
        let mut unit = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..n {
            let q: Vec<f64> = limits
                .iter()
                .map(|(lo, hi)| lo + (hi - lo) * unit())
                .collect();
            let p = chain.fk(&q).unwrap();
            let t = p.translation.vector;
            let r = p.rotation.quaternion();
            let _ = writeln!(
                text,
                "{},{},{},{},{},{},{}",
                t.x, t.y, t.z, r.w, r.i, r.j, r.k
            );
        }
        (IkSolver::new(chain).unwrap(), text)
    }

    #[test]
    fn batch_ik_output_parses_back_to_the_solved_values_bit_for_bit() {
        // More than one read chunk of input, so rows straddle chunk boundaries.
        let (solver, text) = irb2600_poses(10_000);
        assert!(text.len() > CHUNK);
        let dir = std::env::temp_dir().join(format!("armada-ik-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (input_path, out_path) = (dir.join("poses.csv"), dir.join("joints.csv"));
        std::fs::write(&input_path, &text).unwrap();
        let near = vec![0.0; 6];
        ik_csv(&solver, &input_path, &out_path, &near).unwrap();
        let written = std::fs::read_to_string(&out_path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        // The same rows solved directly.
        let mut prev = near.clone();
        let mut q = vec![0.0; 6];
        let mut lines = written.lines();
        assert_eq!(lines.clone().count(), 10_001);
        assert_eq!(lines.next(), Some("ok,q1,q2,q3,q4,q5,q6"));
        for (line, row) in lines.zip(text.lines().skip(1)) {
            let v = parse::numbers(row, "row").unwrap();
            let pose = parse::pose_from(&v, "row").unwrap();
            solver.solve_near_into(&pose, &prev, None, &mut q).unwrap();
            prev.copy_from_slice(&q);
            let back: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
            assert_eq!(back[0], 1.0);
            for (b, want) in back[1..].iter().zip(&q) {
                assert_eq!(b.to_bits(), want.to_bits(), "{line}");
            }
        }
    }

    #[test]
    fn batch_ik_rows_it_cannot_take_fast_are_parsed_or_refused_like_a_single_pose() {
        let (solver, text) = irb2600_poses(3);
        let mut rows = text.lines();
        let header = rows.next().unwrap();
        let first = rows.next().unwrap();
        let near = vec![0.0; 6];
        let run = |body: String| {
            let mut out = Vec::new();
            let text = format!("{header}\n{body}\n");
            let mut r = Rows::new(&solver, &near, Path::new("in.csv"));
            r.take(&text, &mut out, anyhow::Error::new)
                .map(|()| ((r.rows, r.failed), String::from_utf8(out).unwrap()))
        };
        // Unicode blanks around a value, CRLF line ends, blank lines: the same answer.
        let (_, plain) = run(first.to_string()).unwrap();
        let spaced = first.replacen(',', "\u{2003},", 1);
        let (counts, odd) = run(format!("\r\n{spaced}\r\n\n")).unwrap();
        assert_eq!(counts, (1, 0));
        assert_eq!(odd, plain);
        // A bad value is refused in parse::pose's words, with the line number.
        let bad = first.replacen(',', ",x", 1);
        let e = run(bad).unwrap_err().to_string();
        assert!(e.contains("in.csv line 2: value 2 `x"), "{e}");
        let e = run("1,2,3".to_string()).unwrap_err().to_string();
        assert!(e.contains("in.csv line 2: expected 7 values"), "{e}");
    }
}
