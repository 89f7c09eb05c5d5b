//! The exact CLI contract of `armada plan`.

use std::time::Duration;

use armada_e2e::run_armada;

const T: Duration = Duration::from_secs(120);

#[test]
fn plan_writes_csvs_summary_and_figures_and_uses_its_exit_statuses() {
    let _serial = armada_e2e::serial();
    let dir = std::env::temp_dir().join(format!("armada-cli-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = run_armada(
        &[
            "plan",
            "launch/cells/paper-circle.toml",
            "--out",
            dir.to_str().unwrap(),
        ],
        T,
    )
    .unwrap();
    assert_eq!(out.code(), Some(0), "{out:?}");
    for f in [
        "r1.csv",
        "r2.csv",
        "summary.json",
        "joint-angles.svg",
        "joint-velocities.svg",
        "tcp-paths.svg",
        "relative-error.svg",
        "clearance.svg",
    ] {
        assert!(dir.join(f).exists(), "{f} missing");
    }
    // The least distance per pair over the plan, the pair of arms named.
    let svg = std::fs::read_to_string(dir.join("clearance.svg")).unwrap();
    assert!(
        svg.contains("r1–r2") || svg.contains("r2–r1"),
        "no pair in clearance.svg"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["arms"].as_array().unwrap().len(), 2);

    // An invalid cell: status 2, the message names the file and the key.
    let bad = dir.join("bad.toml");
    let text =
        std::fs::read_to_string(armada_e2e::workspace_root().join("launch/cells/chain.toml"))
            .unwrap()
            .replace(
                "../../agents",
                armada_e2e::workspace_root()
                    .join("agents")
                    .to_str()
                    .unwrap(),
            )
            .replace("follows = \"s1\"", "follows = \"nobody\"");
    std::fs::write(&bad, text).unwrap();
    let out = run_armada(
        &[
            "plan",
            bad.to_str().unwrap(),
            "--out",
            dir.join("b").to_str().unwrap(),
        ],
        T,
    )
    .unwrap();
    assert_eq!(out.code(), Some(2), "{out:?}");
    assert!(
        out.stderr.contains("bad.toml") && out.stderr.contains("follows"),
        "{}",
        out.stderr
    );

    // A valid cell that fails preflight: status 4, naming arm and time.
    let far = dir.join("far.toml");
    let text = std::fs::read_to_string(
        armada_e2e::workspace_root().join("tests/cells/unreachable-slave.toml"),
    )
    .unwrap()
    .replace(
        "../../agents",
        armada_e2e::workspace_root()
            .join("agents")
            .to_str()
            .unwrap(),
    );
    std::fs::write(&far, text).unwrap();
    let out = run_armada(
        &[
            "plan",
            far.to_str().unwrap(),
            "--out",
            dir.join("f").to_str().unwrap(),
        ],
        T,
    )
    .unwrap();
    assert_eq!(out.code(), Some(4), "{out:?}");
    assert!(
        out.stderr.contains("far") && out.stderr.contains("t = "),
        "{}",
        out.stderr
    );
    let _ = std::fs::remove_dir_all(&dir);
}
