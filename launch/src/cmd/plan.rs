//! `armada plan CELL --out DIR`.

use anyhow::Context as _;
use armada_motion::{Cell, output, plan_with};

use crate::cli::PlanArgs;

/// Plans the cell, writes the outputs, and prints one line per arm.
pub fn run(args: &PlanArgs) -> anyhow::Result<()> {
    let cell = Cell::load(&args.cell)?;
    let plan = plan_with(&cell, args.until).with_context(|| args.cell.display().to_string())?;
    output::write_plan(&cell, &plan, &args.out)?;
    armada_figures::write_figures(&plan, &args.out)?;
    armada_figures::write_relative_paths(&cell, &plan, &args.out)?;
    armada_figures::write_clearance(&cell, &plan, &args.out)?;
    println!(
        "cell {}: {}, {} every {} s, approach {:.3} s, time scale {:.4}",
        cell.name,
        super::count(cell.arms.len() as u64, "arm"),
        super::count(plan.times.len() as u64, "sample"),
        cell.period,
        plan.approach,
        plan.time_scale
    );
    for s in &plan.summary {
        println!(
            "  {:<10} max speed {:.3} rad/s (j{}), max accel {:.2} rad/s² (j{}), limit margin {:.3} rad (j{}), manipulability ≥ {:.4}, relative error ≤ {:.2e} m",
            s.id,
            s.max_joint_speed,
            s.max_joint_speed_joint,
            s.max_joint_acceleration,
            s.max_joint_acceleration_joint,
            s.min_limit_margin,
            s.min_limit_margin_joint,
            s.min_manipulability,
            s.max_relative_position_error
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}
