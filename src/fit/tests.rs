use super::*;
use crate::course::{Course, Projection};

fn course(points: Vec<[f64; 2]>, closed: bool) -> Course {
    let length_m = crate::course::polyline_length(&points, closed);
    Course {
        name: "test".into(),
        points,
        closed,
        length_m,
        projection: Projection::centred_at(0.0, 0.0),
        warnings: vec![],
    }
}

/// A stadium: straights of `l` along y = ±r, semicircles of radius `r`, counter-clockwise,
/// vertices every `step_deg` in the turns and one in the middle of each straight.
fn stadium(l: f64, r: f64, step_deg: f64, start_shift: usize) -> Vec<[f64; 2]> {
    let mut pts = Vec::new();
    let n = (180.0 / step_deg).round() as usize;
    // Bottom straight from (-l/2, -r) to (l/2, -r), then the right turn about (l/2, 0) ...
    pts.push([0.0, -r]);
    for i in 0..=n {
        let a = -PI / 2.0 + PI * i as f64 / n as f64;
        pts.push([l / 2.0 + r * a.cos(), r * a.sin()]);
    }
    pts.push([0.0, r]);
    for i in 0..=n {
        let a = PI / 2.0 + PI * i as f64 / n as f64;
        pts.push([-l / 2.0 + r * a.cos(), r * a.sin()]);
    }
    let n_pts = pts.len();
    pts.rotate_left(start_shift % n_pts);
    pts
}

#[test]
fn exact_stadium_gives_its_radii_and_length() {
    let c = course(stadium(200.0, 30.0, 12.0, 0), true);
    let f = fit(&c, &FitOptions::default());
    let arcs: Vec<&Segment> = f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .collect();
    assert_eq!(arcs.len(), 2, "{:#?}", f.segments);
    for a in &arcs {
        assert!((a.radius_m.unwrap() - 30.0).abs() < 1e-6, "{a:?}");
        assert!((a.turn_rad - PI).abs() < 1e-6);
        assert_eq!(a.direction, Direction::Left);
    }
    let total: f64 = f.segments.iter().map(|s| s.length_m).sum();
    assert!((total - c.length_m).abs() < 1e-9);
}

#[test]
fn a_turn_across_the_start_line_is_one_turn() {
    // Start the lap in the middle of a turn.
    let c = course(stadium(200.0, 30.0, 12.0, 8), true);
    let f = fit(&c, &FitOptions::default());
    let arcs = f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .count();
    assert_eq!(arcs, 2, "{:#?}", f.segments);
    let total: f64 = f.segments.iter().map(|s| s.length_m).sum();
    assert!((total - c.length_m).abs() < 1e-9);
    // Segments tile the lap: each starts where the previous ended (mod the length).
    for w in f.segments.windows(2) {
        assert!((w[0].end_m - w[1].start_m).abs() < 1e-6, "{:?}", w);
    }
}

#[test]
fn reversed_course_turns_right() {
    let mut pts = stadium(150.0, 40.0, 10.0, 0);
    pts.reverse();
    let f = fit(&course(pts, true), &FitOptions::default());
    assert!(f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .all(|s| s.direction == Direction::Right && s.turn_rad < 0.0));
}
