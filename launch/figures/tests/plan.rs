//! Every figure of a planned cell.

use std::path::PathBuf;

use armada_figures::{FiguresError, write_figures, write_relative_paths};
use armada_motion::{Cell, plan};

use crate::xml::assert_svg;

fn paper_circle() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../cells/paper-circle.toml")
}

#[test]
fn a_plan_writes_its_four_figures() {
    let cell = Cell::load(paper_circle()).unwrap();
    let p = plan(&cell).unwrap();
    let dir = std::env::temp_dir().join(format!("armada-figures-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_figures(&p, &dir).unwrap();
    for fig in [
        "joint-angles.svg",
        "joint-velocities.svg",
        "tcp-paths.svg",
        "relative-error.svg",
    ] {
        let svg = std::fs::read_to_string(dir.join(fig)).unwrap();
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{fig}");
        assert_svg(&svg);
    }
    let paths = std::fs::read_to_string(dir.join("tcp-paths.svg")).unwrap();
    assert!(paths.contains("TCP paths in the world frame (top view)"));
    for arm in &cell.arms {
        assert!(
            paths.contains(&format!(">{}</text>", arm.id)),
            "legend lacks {}",
            arm.id
        );
    }
    let errors = std::fs::read_to_string(dir.join("relative-error.svg")).unwrap();
    assert!(errors.contains(">error (mm)</text>") && errors.contains(">error (deg)</text>"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unwritable_directory_is_an_error_naming_it() {
    let cell = Cell::load(paper_circle()).unwrap();
    let p = plan(&cell).unwrap();
    let file = std::env::temp_dir().join(format!("armada-figures-file-{}", std::process::id()));
    std::fs::write(&file, "not a directory").unwrap();
    let err = write_figures(&p, &file).unwrap_err();
    let FiguresError::Io { path, .. } = &err else {
        panic!("unexpected {err:?}")
    };
    assert_eq!(path, &file);
    assert!(err.to_string().contains(&file.display().to_string()));
    let _ = std::fs::remove_file(&file);
}

#[test]
fn superposition_slaves_are_drawn_in_their_leaders_frame_and_rigid_ones_are_not() {
    let cells = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../cells");
    let dir = std::env::temp_dir().join(format!("armada-figures-rel-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let seam = Cell::load(cells.join("seam.toml")).unwrap();
    write_relative_paths(&seam, &plan(&seam).unwrap(), &dir).unwrap();
    let svg = std::fs::read_to_string(dir.join("relative-paths.svg")).unwrap();
    assert_svg(&svg);
    assert!(svg.contains("r1 in r2&apos;s TCP frame (x–y)"), "{svg}");
    assert!(svg.contains(">x (mm)</text>") && svg.contains(">z (mm)</text>"));
    // A cell of rigid slaves only has no relative path to draw.
    let _ = std::fs::remove_dir_all(&dir);
    let carry = Cell::load(cells.join("paper-carry.toml")).unwrap();
    write_relative_paths(&carry, &plan(&carry).unwrap(), &dir).unwrap();
    assert!(!dir.join("relative-paths.svg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
