//! Charts of known series through the public API: well-formed documents, ticks that cover the
//! data, no non-finite number in the output.

use armada_figures::{Chart, stack_svg};

use crate::xml::{assert_svg, texts_with};

/// The numeric tick labels of one axis: x ticks are centred below the plot, y ticks end left of
/// it, both in the 11 px tick-label group.
fn ticks(svg: &str, anchor: &str) -> Vec<f64> {
    let group = svg
        .split("<g font-size=\"11\" fill=\"#333333\">")
        .nth(1)
        .and_then(|g| g.split("</g>").next())
        .unwrap();
    texts_with(group, &format!("text-anchor=\"{anchor}\""))
        .iter()
        .map(|t| t.parse::<f64>().unwrap())
        .collect()
}

#[test]
fn a_known_series_gives_a_well_formed_document() {
    let pts: Vec<(f64, f64)> = (0..=100)
        .map(|i| {
            let t = f64::from(i) * 0.1;
            (t, 2.0 * t.sin())
        })
        .collect();
    let svg = Chart::new("r1: joint angles", "t (s)", "angle (rad)")
        .with_series("j1", pts)
        .to_svg(900, 360);
    let elements = assert_svg(&svg);
    assert_eq!(elements.iter().filter(|e| *e == "polyline").count(), 1);
    assert!(svg.contains("width=\"900\" height=\"360\""));
    assert!(svg.contains(">r1: joint angles</text>"));
    assert!(svg.contains(">t (s)</text>"));
    assert!(svg.contains(">angle (rad)</text>"));
    assert!(svg.contains(">j1</text>"));
}

#[test]
fn axis_ticks_cover_the_data_range() {
    for (x0, x1, y0, y1) in [
        (0.0, 10.0, -2.0, 2.0),
        (-0.37, 0.91, 1e-4, 7e-4),
        (100.0, 1234.5, -3.3, -1.1),
        (0.0, 3.0, 5.0, 5.0),
    ] {
        let chart = Chart::new("t", "x", "y").with_series("s", vec![(x0, y0), (x1, y1)]);
        let svg = chart.to_svg(800, 400);
        assert_svg(&svg);
        for (ticks, lo, hi) in [
            (ticks(&svg, "middle"), x0, x1),
            (ticks(&svg, "end"), y0, y1),
        ] {
            assert!(ticks.len() >= 2, "{ticks:?}");
            let first = ticks.iter().copied().fold(f64::INFINITY, f64::min);
            let last = ticks.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let slack = (last - first) * 1e-6;
            assert!(
                first <= lo + slack && last >= hi - slack,
                "{ticks:?} vs {lo}..{hi}"
            );
            if lo == hi {
                assert!(
                    first < lo && last > hi,
                    "a constant series gets a padded range"
                );
            }
            assert!(
                ticks.windows(2).all(|w| w[0] < w[1]),
                "ticks in order {ticks:?}"
            );
        }
    }
}

#[test]
fn non_finite_values_never_reach_the_document() {
    let nasty = vec![
        (0.0, 1.0),
        (f64::NAN, 2.0),
        (1.0, f64::INFINITY),
        (2.0, f64::NEG_INFINITY),
        (3.0, 0.5),
        (f64::NAN, f64::NAN),
    ];
    for equal in [false, true] {
        let chart = Chart::new("with gaps", "x", "y")
            .with_series("a", nasty.clone())
            .with_series("b", vec![(f64::NAN, 0.0); 3])
            .equal_aspect(equal);
        let svg = chart.to_svg(640, 320);
        assert_svg(&svg);
        for v in ticks(&svg, "middle").into_iter().chain(ticks(&svg, "end")) {
            assert!(v.is_finite());
        }
    }
    let only_nan = Chart::new("nothing", "x", "y").with_series("a", vec![(f64::NAN, f64::NAN)]);
    let svg = stack_svg(&[only_nan], 600, 300);
    assert_svg(&svg);
    assert!(svg.contains("no data"));
}

#[test]
fn stacked_charts_share_one_root() {
    let a = Chart::new("a", "t (s)", "error (mm)").with_series("x", vec![(0.0, 0.0), (1.0, 1.0)]);
    let b = Chart::new("b", "t (s)", "error (deg)").with_series("roll", vec![(0.0, 1.0)]);
    let svg = stack_svg(&[a, b], 900, 300);
    let elements = assert_svg(&svg);
    assert_eq!(elements.iter().filter(|e| *e == "svg").count(), 1);
    assert!(svg.contains("height=\"600\""));
    assert!(svg.contains(">error (mm)</text>") && svg.contains(">error (deg)</text>"));
}
