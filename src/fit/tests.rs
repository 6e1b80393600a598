use super::*;
use crate::course::{Course, Projection};

/// `fit` with the trace's noise given as `noise_m`.
fn fit_at(course: &Course, noise_m: f64) -> FittedCourse {
    fit(
        course,
        &FitOptions {
            noise_m,
            ..FitOptions::default()
        },
    )
}

/// The fitted arc whose middle lies nearest `q`, and how far from it.
fn arc_nearest<'a>(c: &Course, f: &'a FittedCourse, q: [f64; 2]) -> Option<(&'a Segment, f64)> {
    f.segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .map(|s| (s, dist(c.point_at(0.5 * (s.start_m + s.end_m)), q)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

pub(crate) fn course(points: Vec<[f64; 2]>, closed: bool) -> Course {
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

/// A random synthetic closed lap traced by hand at 1 m of noise, from `seed`.
fn hand_lap(seed: u64) -> Course {
    let mut rng = crate::rng::Rng::new(seed);
    let syn = crate::synthetic::trace(crate::synthetic::random_pieces(&mut rng), 1.0, &mut rng);
    course(syn.trace_xy, true)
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

#[test]
fn clothoid_transitions_are_found_with_their_length_and_the_arc_radius() {
    use crate::synthetic::{trace, Piece};
    // A rounded square: four 90° turns of radius 50 m, each entered and left through a
    // 30 m clothoid (which turns 0.3 rad), traced as a person would (a vertex every
    // 6–18° in curves) without noise.
    let k = 1.0 / 50.0;
    let side = [
        Piece::Straight(200.0),
        Piece::Transition(30.0, 0.0, k),
        Piece::Arc(50.0, PI / 2.0 - 30.0 / 50.0),
        Piece::Transition(30.0, k, 0.0),
    ];
    let pieces: Vec<Piece> = side.iter().cycle().take(16).copied().collect();
    let syn = trace(pieces, 0.0, &mut crate::rng::Rng::new(5));
    let f = fit_at(&course(syn.trace_xy.clone(), true), 0.05);
    let kinds: Vec<SegmentKind> = f.segments.iter().map(|s| s.kind).collect();
    let transitions: Vec<&Segment> = f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Transition)
        .collect();
    assert_eq!(transitions.len(), 8, "{kinds:?}");
    for t in &transitions {
        assert!((t.length_m - 30.0).abs() < 3.0, "{t:?}");
        assert!((t.turn_rad - 0.3).abs() < 0.03, "{t:?}");
        assert_eq!(
            t.radius_m.map(|r| (r - 50.0).abs() < 1.0),
            Some(true),
            "{t:?}"
        );
    }
    for a in f.segments.iter().filter(|s| s.kind == SegmentKind::Arc) {
        assert!((a.radius_m.unwrap() - 50.0).abs() < 1.0, "{a:?}");
    }
    let total: f64 = f.segments.iter().map(|s| s.length_m).sum();
    assert!((total - f.length_m).abs() < 1e-6);
    // The weights see the transitions as curvature rising from 0 to 1/R.
    let w = crate::weights::Weights::from_fit(&f).unwrap();
    let widest = w.turns().iter().map(|t| t.radius_m).fold(0.0, f64::max);
    assert!(widest > 300.0, "the clothoids' gentle ends: {widest}");
}

/// `n` corners of `corner` pieces with a 200 m straight before each.
fn corner_lap(n: usize, corner: &[crate::synthetic::Piece]) -> Vec<crate::synthetic::Piece> {
    let mut pieces = Vec::new();
    for _ in 0..n {
        pieces.push(crate::synthetic::Piece::Straight(200.0));
        pieces.extend_from_slice(corner);
    }
    pieces
}

/// `n` corners of `corner` pieces (each turning 360°/n), 200 m straights between them,
/// traced with `noise_m` of noise (a vertex every 6–18° of heading) and fitted: the arcs
/// of the lap.
fn fitted_lap(
    n: usize,
    corner: &[crate::synthetic::Piece],
    noise_m: f64,
    seed: u64,
) -> Vec<Segment> {
    let syn = crate::synthetic::trace(
        corner_lap(n, corner),
        noise_m,
        &mut crate::rng::Rng::new(seed),
    );
    let f = fit_at(&course(syn.trace_xy.clone(), true), noise_m);
    f.segments
        .into_iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .collect()
}

#[test]
fn compound_turns_split_into_their_two_radii() {
    use crate::synthetic::Piece;
    // A stadium whose two ends are each 90° at 25 m, then 90° at 70 m.
    let corner = [Piece::Arc(25.0, PI / 2.0), Piece::Arc(70.0, PI / 2.0)];
    let (mut corners, mut split) = (0, 0);
    for seed in 1..=10 {
        let arcs = fitted_lap(2, &corner, 0.5, seed);
        corners += 2;
        // A split corner: an arc near 25 m followed by one near 70 m.
        split += arcs
            .windows(2)
            .filter(|p| {
                let (a, b) = (p[0].radius_m.unwrap(), p[1].radius_m.unwrap());
                (a - 25.0).abs() < 0.15 * 25.0 && (b - 70.0).abs() < 0.15 * 70.0
            })
            .count();
    }
    eprintln!("split {split} of {corners}");
    assert!(
        split * 10 >= corners * 8,
        "{split} of {corners} corners split"
    );
}

#[test]
fn a_split_turns_two_circles_meet_with_one_tangent() {
    use crate::synthetic::Piece;
    // The same compound corners. The loss goes as the bending ∫κ² ds, π/2 · (1/25 + 1/70)
    // per corner. Two circles fitted each to its own side of the split vertex trade their
    // radii across the junction (the median lap was 40 % off, the tight circle too tight
    // over too long a stretch); joined with a common tangent, 5 %.
    let corner = [Piece::Arc(25.0, PI / 2.0), Piece::Arc(70.0, PI / 2.0)];
    let truth = 2.0 * PI / 2.0 * (1.0 / 25.0 + 1.0 / 70.0);
    let mut errs: Vec<f64> = (1..=20)
        .map(|seed| {
            let bending: f64 = fitted_lap(2, &corner, 0.5, seed)
                .iter()
                .map(|a| a.length_m / a.radius_m.unwrap().powi(2))
                .sum();
            (bending / truth - 1.0).abs()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    assert!(median < 0.10, "median |bending error| {median:.4}");
}

#[test]
fn plain_turns_stay_whole_and_their_intervals_hold_the_radius() {
    use crate::synthetic::Piece;
    let corner = [Piece::Arc(40.0, PI / 2.0)];
    let (mut arcs, mut covered) = (0, 0);
    for seed in 1..=10 {
        for a in fitted_lap(4, &corner, 0.5, seed) {
            arcs += 1;
            let (r, se) = (a.radius_m.unwrap(), a.radius_se_m.unwrap());
            covered += usize::from((r - 40.0).abs() <= 1.96 * se);
        }
    }
    eprintln!("arcs {arcs} covered {covered}");
    assert_eq!(arcs, 40, "no corner split or lost");
    assert!(
        covered * 100 >= arcs * 85,
        "{covered} of {arcs} intervals hold 40 m"
    );
}

#[test]
fn the_bootstrap_spread_matches_the_analytic_error_where_the_segmentation_is_stable() {
    use crate::synthetic::{trace, Piece};
    // Four 40 m corners of 90° between 200 m straights: every corner is found whole, so
    // the refits' spread and the fit's own error estimate the same thing (the refits
    // also catch the odd refit that splits the corner, which widens some spreads).
    // Those spreads make the ratios bimodal: a third of the arcs have a ratio above 2,
    // so over 6 laps one arc moved the median from 1.6 to 2.5 (under a change since
    // withdrawn), where over 24 laps it reads 1.20 (1.26 under that change).
    let pieces = corner_lap(4, &[Piece::Arc(40.0, PI / 2.0)]);
    let options = FitOptions {
        noise_m: 0.5,
        ..FitOptions::default()
    };
    let mut ratios = Vec::new();
    for seed in 1..=24 {
        let syn = trace(pieces.clone(), 0.5, &mut crate::rng::Rng::new(seed));
        let c = course(syn.trace_xy, true);
        let (once, _, kind) = fit_measured(&c, &options, None);
        let refits = bootstrap::refits(&c, &options, kind, once.noise_m, 64, seed, 0);
        let sd = bootstrap::radius_sd(&once, &refits);
        for (s, sd) in once.segments.iter().zip(sd) {
            if let (Some(se), Some(sd)) = (s.radius_se_m, sd) {
                ratios.push(sd / se);
            }
        }
    }
    assert_eq!(ratios.len(), 96, "every corner matched in its refits");
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    eprintln!("bootstrap / analytic: {ratios:?}");
    assert!((0.7..1.4).contains(&median), "median ratio {median}");
}

#[test]
fn a_fit_is_reproducible_and_its_errors_never_fall_below_the_analytic_ones() {
    let c = hand_lap(21);
    let options = FitOptions::default();
    let a = fit(&c, &options);
    let ses = |f: &FittedCourse| f.segments.iter().map(|s| s.radius_se_m).collect::<Vec<_>>();
    assert_eq!(
        ses(&a),
        ses(&fit(&c, &options)),
        "the refits' noise is seeded by the course"
    );
    let analytic = fit(
        &c,
        &FitOptions {
            bootstrap_replicates: 0,
            ..options
        },
    );
    let (mut arcs, mut raised) = (0, 0);
    for (s, t) in a.segments.iter().zip(&analytic.segments) {
        assert_eq!(
            s.radius_m, t.radius_m,
            "the bootstrap leaves the radii alone"
        );
        if let (Some(se), Some(own)) = (s.radius_se_m, t.radius_se_m) {
            assert!(se >= own, "{s:?}");
            arcs += 1;
            raised += usize::from(se > own);
        }
    }
    eprintln!("{raised} of {arcs} standard errors raised");
    assert!(arcs >= 5 && raised >= 1);
}

#[test]
fn a_lap_traced_from_another_vertex_gets_the_same_fit_and_refits() {
    use crate::synthetic::{random_pieces, trace};
    let mut rng = crate::rng::Rng::new(22);
    let syn = trace(random_pieces(&mut rng), 1.0, &mut rng);
    let a = fit(&course(syn.trace_xy.clone(), true), &FitOptions::default());
    // Each fit's arcs by radius: radius, start (moved by `shift` round the lap).
    let arcs = |f: &FittedCourse, shift: f64| -> Vec<(f64, f64)> {
        let mut v: Vec<_> = f
            .segments
            .iter()
            .filter(|s| s.kind == SegmentKind::Arc)
            .map(|s| {
                (
                    s.radius_m.unwrap(),
                    (s.start_m + shift).rem_euclid(f.length_m),
                )
            })
            .collect();
        v.sort_by(|x, y| x.0.total_cmp(&y.0));
        v
    };
    let n = syn.trace_xy.len();
    for k in [1, n / 3, n / 2] {
        let mut pts = syn.trace_xy.clone();
        pts.rotate_left(k);
        let b = fit(&course(pts, true), &FitOptions::default());
        // The rotated lap's distances start k vertices on.
        let shift = crate::course::polyline_length(&syn.trace_xy[..=k], false);
        let (aa, bb) = (arcs(&a, 0.0), arcs(&b, shift));
        assert_eq!(aa.len(), bb.len(), "rotated by {k}");
        for (x, y) in aa.iter().zip(&bb) {
            let gap = (x.1 - y.1).abs();
            assert!(
                (x.0 - y.0).abs() < 1e-9 && gap.min(a.length_m - gap) < 1e-6,
                "rotated by {k}: {x:?} against {y:?}"
            );
        }
        // The same refits: each one's arcs, whatever vertex its noise began at.
        assert_eq!(a.replicates.len(), b.replicates.len());
        for (ra, rb) in a.replicates.iter().zip(&b.replicates) {
            let radii =
                |f: &FittedCourse| arcs(f, 0.0).into_iter().map(|x| x.0).collect::<Vec<_>>();
            assert_eq!(radii(ra), radii(rb), "rotated by {k}");
        }
    }
}

#[test]
fn a_logged_traces_refits_are_taken_as_logged_though_their_noise_looks_hand_traced() {
    // Four 40 m corners logged a vertex every 5 m at 1.2 m of noise.
    let pieces = corner_lap(4, &[crate::synthetic::Piece::Arc(40.0, PI / 2.0)]);
    let syn = crate::synthetic::logged(pieces, 5.0, 1.2, &mut crate::rng::Rng::new(1));
    let c = course(syn.trace_xy, true);
    let options = FitOptions {
        noise_m: 1.2,
        ..FitOptions::default()
    };
    let (once, _, kind) = fit_measured(&c, &options, None);
    assert_eq!(kind, TraceKind::Logged);
    // The first refit's trace: its noise, added to the trace's own, leaves edges as
    // uneven as a hand trace's.
    let mut again = c.clone();
    let mut rng = crate::rng::Rng::new(0);
    for p in &mut again.points {
        p[0] += once.noise_m * rng.normal();
        p[1] += once.noise_m * rng.normal();
    }
    let w = Work::new(&again);
    assert_ne!(working_noise(&w.pts, 1.2, None).kind, kind);
    let refit = &bootstrap::refits(&c, &options, kind, once.noise_m, 1, 0, 0)[0];
    let radii = |f: &FittedCourse| f.segments.iter().map(|s| s.radius_m).collect::<Vec<_>>();
    assert_eq!(radii(refit), radii(&fit_once(&again, &options, Some(kind))));
    assert_ne!(radii(refit), radii(&fit_once(&again, &options, None)));
}

#[test]
fn the_mileage_refits_trace_puts_each_fitted_arcs_vertices_on_its_circle_and_no_others() {
    let c = hand_lap(5);
    let fitted = fit_at(&c, 1.0);
    let drawn = bootstrap::as_fitted(&c, &fitted);
    let (mut on_arcs, mut kept) = (0, 0);
    let mut s = 0.0;
    for k in 0..c.points.len() {
        if k > 0 {
            s += dist(c.points[k - 1], c.points[k]);
        }
        let (p, q) = (c.points[k], drawn.points[k]);
        let arc = fitted.segments.iter().find(|g| {
            g.kind == SegmentKind::Arc
                && [s, s + c.length_m]
                    .iter()
                    .any(|&x| g.start_m < x && x < g.end_m)
        });
        match arc.filter(|g| g.radius_se_m.unwrap() < g.radius_m.unwrap()) {
            Some(g) => {
                let off = (dist(q, g.centre.unwrap()) - g.radius_m.unwrap()).abs();
                assert!(off < 1e-9, "vertex {k} is {off} m off its arc's circle");
                // Moved along its radius, not round the circle.
                let (a, b) = (
                    [p[0] - g.centre.unwrap()[0], p[1] - g.centre.unwrap()[1]],
                    [q[0] - g.centre.unwrap()[0], q[1] - g.centre.unwrap()[1]],
                );
                assert!(
                    (a[0] * b[1] - a[1] * b[0]).abs()
                        < 1e-9 * dist(p, g.centre.unwrap()) * g.radius_m.unwrap()
                );
                on_arcs += 1;
            }
            None => {
                assert_eq!(p, q, "vertex {k} is on no fitted arc");
                kept += 1;
            }
        }
    }
    assert!(on_arcs >= 20 && kept >= 5, "{on_arcs} on arcs, {kept} kept");
    assert!(c
        .points
        .iter()
        .zip(&drawn.points)
        .any(|(p, q)| dist(*p, *q) > 0.05));
}

#[test]
fn the_mileage_refits_are_of_the_fitted_trace_and_the_radius_errors_of_the_trace() {
    let c = hand_lap(6);
    let options = FitOptions::default();
    let full = fit(&c, &options);
    let (analytic, measured, kind) = fit_measured(&c, &options, None);
    assert!(
        measured.is_none(),
        "a hand trace: its refits' noise is the fit's residual"
    );
    let (seed, start) = refit_seed(&c);
    let reps = options.bootstrap_replicates;
    let of =
        |t: &Course, n: usize| bootstrap::refits(t, &options, kind, full.noise_m, n, seed, start);
    let drawn_reps = bootstrap::INTERVAL_REPLICATES_PER_REFIT * reps;
    let of_drawn = of(&bootstrap::as_fitted(&c, &analytic), drawn_reps);
    let of_trace = of(&c, reps);
    let radii = |f: &FittedCourse| f.segments.iter().map(|s| s.radius_m).collect::<Vec<_>>();
    assert_eq!(full.replicates.len(), drawn_reps);
    for (a, b) in full.replicates.iter().zip(&of_drawn) {
        assert_eq!(radii(a), radii(b));
    }
    assert!(full
        .replicates
        .iter()
        .zip(&of_trace)
        .any(|(a, b)| radii(a) != radii(b)));
    let sd = bootstrap::radius_sd(&analytic, &of_trace);
    for ((s, own), sd) in full.segments.iter().zip(&analytic.segments).zip(sd) {
        let want = match (own.radius_se_m, sd) {
            (Some(se), Some(sd)) => Some(se.max(sd)),
            (se, None) => se,
            (None, sd) => sd,
        };
        assert_eq!(s.radius_se_m, want);
    }
}

#[test]
fn an_arc_no_circle_fits_turns_its_length_over_its_radius() {
    // A stand-in circle (a turn drawn as one vertex where its chords meet) has no trace
    // vertex on it: seen from its centre, the trace at its ends can sweep any angle (a
    // 2.7 m stand-in of 6.5 m swept −184° at 2 m of noise). Over 120 synthetic laps at
    // 2 m of noise, every one turns by its length over its radius.
    let options = FitOptions {
        noise_m: 2.0,
        bootstrap_replicates: 0,
        ..FitOptions::default()
    };
    let mut rng = crate::rng::Rng::new(7);
    let mut stand_ins = 0;
    for _ in 0..120 {
        let pieces = crate::synthetic::random_pieces(&mut rng);
        let syn = crate::synthetic::trace(pieces, 2.0, &mut rng);
        let fitted = fit(&course(syn.trace_xy, true), &options);
        let stand_in = |s: &&Segment| s.kind == SegmentKind::Arc && s.rms_m.is_nan();
        for s in fitted.segments.iter().filter(stand_in) {
            stand_ins += 1;
            let r = s.radius_m.expect("an arc");
            assert!(
                (s.turn_rad.abs() - s.length_m / r).abs() < 1e-9,
                "{s:?} turns {:.1}°, not {:.1}°",
                s.turn_rad.to_degrees(),
                (s.length_m / r).to_degrees()
            );
        }
    }
    assert!(stand_ins >= 20, "{stand_ins} stand-ins");
}

#[test]
fn simplify_keeps_a_straights_ends_and_a_curves_shape() {
    let mut rng = crate::rng::Rng::new(4);
    // 200 m of straight at 0.1 m of noise, then a quarter circle of 30 m, a vertex a metre.
    let mut pts: Vec<[f64; 2]> = (0..=200).map(|i| [i as f64, 0.1 * rng.normal()]).collect();
    let n_arc = (30.0 * PI / 2.0) as usize;
    for i in 1..=n_arc {
        let a = i as f64 / 30.0;
        pts.push([200.0 + 30.0 * a.sin(), 30.0 - 30.0 * a.cos()]);
    }
    let kept = simplify(&pts, 0.4);
    let keep: Vec<usize> = kept.iter().map(|k| k.0).collect();
    // Its two ends and at most a few of the noise's extremes out of 201.
    let on_straight = keep.iter().filter(|&&k| k <= 200).count();
    assert!(on_straight <= 6, "{keep:?}");
    // The curve: a vertex every √(8Rε) ≈ 9.8 m or closer, so 47 m of arc keeps at least 4.
    let on_curve = keep.iter().filter(|&&k| k > 200).count();
    assert!((4..=12).contains(&on_curve), "{keep:?}");
    // Every dropped vertex lies within ε of the chord between its kept neighbours'
    // anchors, and each anchor lies within the noise's reach of its vertex.
    for w in kept.windows(2) {
        for q in &pts[w[0].0 + 1..w[1].0] {
            let (p, _) = crate::course::nearest_on_segment(*q, w[0].1, w[1].1);
            assert!(dist(p, *q) <= 0.4 + 1e-12);
        }
    }
    for &(k, a) in &kept {
        assert!(
            dist(a, pts[k]) < 0.5,
            "vertex {k} anchored {} m away",
            dist(a, pts[k])
        );
    }
}

#[test]
fn simplify_keeps_a_straights_outlier_alone_not_with_its_neighbours() {
    // A straight a vertex every 5 m, one vertex 3ε off it. Chords from the outlier itself
    // put its neighbours 2.7–2.9ε off them, and they were kept too: a zigzag of three
    // vertices 5 m apart. From its anchor they lie within ε.
    let eps = 2.0;
    let mut pts: Vec<[f64; 2]> = (0..=40).map(|i| [5.0 * i as f64, 0.0]).collect();
    pts[10][1] = 3.0 * eps;
    let keep: Vec<usize> = simplify(&pts, eps).into_iter().map(|k| k.0).collect();
    assert_eq!(keep, vec![0, 10, 40]);
}

#[test]
fn a_logged_traces_moving_average_leaves_less_noise_and_keeps_tight_turns() {
    // A 30 m circle logged a vertex a metre, 0.5 m of noise.
    let mut rng = crate::rng::Rng::new(3);
    let (r, sigma) = (30.0, 0.5);
    let n = (2.0 * PI * r) as usize;
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = i as f64 / r;
            [
                r * a.cos() + sigma * rng.normal(),
                r * a.sin() + sigma * rng.normal(),
            ]
        })
        .collect();
    let (smoothed, left) = super::smooth_for_turns(&pts, sigma);
    let vertices = (sigma / left).powi(2).round() as usize;
    assert!(vertices >= 3 && vertices % 2 == 1, "{vertices} vertices");
    let h = vertices / 2;
    let off: Vec<f64> = smoothed[h..n - h]
        .iter()
        .map(|p| p[0].hypot(p[1]) - r)
        .collect();
    let mean = off.iter().sum::<f64>() / off.len() as f64;
    let rms = (off.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / off.len() as f64).sqrt();
    // The noise left is about σ/√k, and the average moves inward by about L²/(24R).
    assert!(rms < 1.3 * left, "rms {rms} against {left}");
    let window = vertices as f64;
    assert!(
        mean.abs() < window * window / (24.0 * r) + 0.1,
        "shift {mean}"
    );
}

#[test]
fn a_turns_arcs_turn_no_further_than_its_lines() {
    use crate::synthetic::Piece;
    // Laps of four 90° corners of 20 m, hand-traced (a vertex every 6–18° of heading in
    // the corners, every 30–300 m on the straights) with 0.5 m of noise. A circle held
    // tangent to two lines turns as far as they deflect; over the lap, 360°.
    let corner = [Piece::Arc(20.0, PI / 2.0)];
    let mut worst = 0.0f64;
    for seed in 1..=30 {
        let turned: f64 = fitted_lap(4, &corner, 0.5, seed)
            .iter()
            .map(|a| a.length_m / a.radius_m.unwrap())
            .sum();
        worst = worst.max(turned.to_degrees());
    }
    // Without the shortening, up to 400.6°.
    assert!(worst < 370.0, "a lap's arcs turned {worst:.1}°");
}

#[test]
fn a_split_turn_begins_and_ends_where_its_outer_circles_meet_the_lines() {
    use crate::synthetic::Piece;
    // Corners of three radii (20, 50 and 120 m, 30° each), which split into three or
    // more circles, or into two that the compound pair does not take. Where the outer
    // ends were the tangent points of the single circle the split rejected, the ends
    // were 23.9 m off at the median (p90 36.2 m); now 5.4 m (11.3 m).
    let corner = [
        Piece::Arc(20.0, PI / 6.0),
        Piece::Arc(50.0, PI / 6.0),
        Piece::Arc(120.0, PI / 6.0),
    ];
    let arc_m = (20.0 + 50.0 + 120.0) * PI / 6.0;
    let lap_m = 4.0 * (200.0 + arc_m);
    let mut errs = Vec::new();
    for seed in 1..=20 {
        let syn =
            crate::synthetic::trace(corner_lap(4, &corner), 0.5, &mut crate::rng::Rng::new(seed));
        let c = course(syn.trace_xy.clone(), true);
        let f = fit_at(&c, 0.5);
        // Distances along the trace's chords are a little shorter than along the lap.
        let scale = c.length_m / lap_m;
        for k in 0..4 {
            let s_in = (200.0 + k as f64 * (200.0 + arc_m)) * scale;
            let s_out = s_in + arc_m * scale;
            let own: Vec<&Segment> = f
                .segments
                .iter()
                .filter(|s| {
                    s.kind == SegmentKind::Arc
                        && s.end_m > s_in - 100.0
                        && s.start_m < s_out + 100.0
                })
                .collect();
            let (Some(first), Some(last)) = (own.first(), own.last()) else {
                continue;
            };
            errs.push((first.start_m - s_in).abs().max((last.end_m - s_out).abs()));
        }
    }
    errs.sort_by(f64::total_cmp);
    let (median, p90) = (errs[errs.len() / 2], errs[errs.len() * 9 / 10]);
    eprintln!(
        "corners {} median {median:.1} m, p90 {p90:.1} m",
        errs.len()
    );
    assert!(errs.len() >= 70, "corners found: {}", errs.len());
    assert!(median < 10.0, "median {median:.1} m");
}

#[test]
fn a_vertex_that_turns_like_a_straight_is_no_bridge_between_two_turns() {
    // Two runs of three vertices turning 0.2 rad each, one vertex between them. With
    // 60 m edges (an arc of 300 m), a vertex that turns nothing lies on a 120 m straight:
    // its heading noise at 0.5 m is 0.017 rad, where the arc would turn it 0.2. With
    // 8 m edges (an arc of 40 m), its noise is 0.125 rad and the same vertex is a flipped
    // vertex of one turn.
    let theta = [0.0, 0.2, 0.2, 0.2, -0.01, 0.2, 0.2, 0.2, 0.0];
    for (edge_m, turns) in [(60.0, 2), (8.0, 1)] {
        let runs = find_runs(
            &theta,
            &|_| edge_m,
            0.5,
            MAX_BEND_RADIUS_M,
            &FitOptions::default(),
        );
        assert_eq!(runs.len(), turns, "{edge_m} m edges: {runs:?}");
    }
}

/// The runs `find_runs` finds in a trace's vertex turns (degrees) and edges (metres) at
/// `sigma_m` of noise.
fn runs_of_trace(theta_deg: &[f64], edges: &[f64], sigma_m: f64) -> Vec<Run> {
    let theta: Vec<f64> = theta_deg.iter().map(|t| t.to_radians()).collect();
    find_runs(
        &theta,
        &|i| edges[i],
        sigma_m,
        MAX_BEND_RADIUS_M,
        &FitOptions::default(),
    )
}

#[test]
fn two_vertices_seed_a_turn_at_half_a_deviation_less_than_one_vertex_alone() {
    // 10.6° over 60 m edges at 2 m of noise is 2.78 deviations of the end edges'
    // heading noise (3.82°). Turned by two vertices of 5.3° it is a turn (over 2.5; fit
    // v49 asked 3 of it).
    let two = runs_of_trace(&[0.0, 0.0, 5.3, 5.3, 0.0, 0.0, 0.0], &[60.0; 6], 2.0);
    assert_eq!(two.len(), 1, "{two:?}");
    assert_eq!((two[0].first, two[0].last), (2, 3), "{two:?}");
    // Turned by one vertex whose neighbours' far edges are short, so that only its own
    // window carries it, it needs 3: 10.6° is not a turn, 11.6° (3.04) is.
    let edges = [6.0, 6.0, 60.0, 60.0, 6.0, 6.0];
    let one = runs_of_trace(&[0.0, 0.0, 0.0, 10.6, 0.0, 0.0, 0.0], &edges, 2.0);
    assert!(one.is_empty(), "{one:?}");
    let lone = runs_of_trace(&[0.0, 0.0, 0.0, 11.6, 0.0, 0.0, 0.0], &edges, 2.0);
    assert_eq!(lone.len(), 1, "{lone:?}");
    // Between edges as long as its own, a lone vertex's windows with a neighbour that
    // does not turn carry its change on as long edges, so the relief reaches it too.
    let alike = runs_of_trace(&[0.0, 0.0, 0.0, 10.6, 0.0, 0.0, 0.0], &[60.0; 6], 2.0);
    assert_eq!(alike.len(), 1, "{alike:?}");
}

/// The runs of a hand trace's working polyline `pts` at noise `sigma_m`, found as
/// `fit_measured` finds them: the window tests, the flat ends trimmed, then chicanes.
fn runs_of_polyline(pts: &[[f64; 2]], sigma_m: f64) -> (Vec<Run>, Vec<Run>) {
    let theta = heading_changes(pts.len(), &|i| pts[i]);
    let edge_len = |i: usize| dist(pts[i], pts[i + 1]);
    let options = FitOptions {
        noise_m: sigma_m,
        ..FitOptions::default()
    };
    let mut runs = find_runs(&theta, &edge_len, sigma_m, MAX_BEND_RADIUS_M, &options);
    trim_flat_ends(&mut runs, &theta, &edge_len, sigma_m, &options);
    let before = runs.clone();
    find_chicanes(&mut runs, &theta, &|i| pts[i], &edge_len, sigma_m, &options);
    (before, runs)
}

/// A chicane from a synthetic hand trace at 2 m of noise (seed 7, lap 20), as the working
/// polyline keeps it: a 58 m left turning 43° then a 16 m right turning 40°, between
/// straights of 199 and 219 m.
const LAP_20_CHICANE: [[f64; 2]; 7] = [
    [397.5, -622.62],
    [455.57, -599.53],
    [591.34, -522.21],
    [595.68, -513.84],
    [607.77, -500.0],
    [715.47, -429.87],
    [801.26, -378.48],
];

#[test]
fn a_chicane_whose_heading_changes_cancel_is_found_by_the_offset_of_its_straights() {
    // Thinned to 8 m edges, its vertices turn +33°, -14° and -16° on edges of 9 and
    // 18 m: no window is significant, but the exit straight runs 13 m left of the entry
    // straight's line.
    let pts = LAP_20_CHICANE;
    let (before, runs) = runs_of_polyline(&pts, 2.0);
    assert!(before.is_empty(), "{before:?}");
    assert_eq!(runs.len(), 2, "{runs:?}");
    assert_eq!(
        (runs[0].first, runs[0].last, runs[0].sign),
        (2, 2, 1.0),
        "{runs:?}"
    );
    assert_eq!(
        (runs[1].first, runs[1].last, runs[1].sign),
        (3, 4, -1.0),
        "{runs:?}"
    );
    // Mirrored, it is a right then a left.
    let mirrored: Vec<[f64; 2]> = pts.iter().map(|p| [p[0], -p[1]]).collect();
    let (_, runs) = runs_of_polyline(&mirrored, 2.0);
    let signs: Vec<f64> = runs.iter().map(|r| r.sign).collect();
    assert_eq!(signs, [-1.0, 1.0], "{runs:?}");
    // A straight drawn with the same edges, its vertices off the line by up to 1.5 m
    // (within the noise): no turn.
    let straight = [
        [-200.0, 0.0],
        [-140.0, 0.0],
        [0.0, 1.5],
        [9.0, -1.5],
        [27.0, 1.0],
        [160.0, -0.5],
        [260.0, 0.0],
    ];
    let (_, runs) = runs_of_polyline(&straight, 2.0);
    assert!(runs.is_empty(), "{runs:?}");
}

#[test]
fn a_chicane_with_a_run_on_each_side_of_a_free_vertex_is_left_as_its_runs() {
    // The chicane above with both halves already runs, the middle vertex in neither:
    // its offset is as plain, but a window holding two runs is no half to add (a
    // first version added the vertices after the first run as a run over the second).
    let pts = LAP_20_CHICANE;
    let theta = heading_changes(pts.len(), &|i| pts[i]);
    let edge_len = |i: usize| dist(pts[i], pts[i + 1]);
    let run = |first: usize, sign: f64| Run {
        first,
        last: first,
        sign,
        turn: theta[first],
    };
    let mut runs = vec![run(2, 1.0), run(4, -1.0)];
    let options = FitOptions {
        noise_m: 2.0,
        ..FitOptions::default()
    };
    find_chicanes(&mut runs, &theta, &|i| pts[i], &edge_len, 2.0, &options);
    let ends: Vec<(usize, usize)> = runs.iter().map(|r| (r.first, r.last)).collect();
    assert_eq!(ends, [(2, 2), (4, 4)], "{runs:?}");
}

#[test]
fn a_straight_drawn_as_two_chords_between_two_turns_splits_their_run() {
    // From a synthetic hand trace at 0.5 m of noise: a 62 m left turn of three vertices,
    // a 92 m straight drawn as two chords of 53 and 54 m, and a 64 m left turn. The
    // vertex on the straight turns 3.9° (the chords leave the turns' inner vertices),
    // which its long edges make significant, but the neighbours' curvature would turn
    // it about 16°: it is the straight's, and the turns are two.
    let theta_deg = [
        0.0, 14.01, 15.29, 16.93, 3.92, 3.87, 10.2, 16.89, 8.0, 20.59, 0.0,
    ];
    let edges = [63.8, 13.8, 14.6, 53.2, 54.3, 15.7, 10.2, 20.2, 8.0, 17.3];
    let runs = runs_of_trace(&theta_deg, &edges, 0.5);
    assert_eq!(runs.len(), 2, "{runs:?}");
    assert_eq!((runs[0].first, runs[0].last), (1, 3), "{runs:?}");
    assert!(runs[1].first > 4, "{runs:?}");
}

#[test]
fn a_runs_vertices_on_the_straight_are_trimmed_and_its_tangent_points_kept() {
    // A turn of four vertices 20 m apart, turning 0.2 rad each (an arc of 100 m), whose
    // run also took two vertices of the straight before it, 150 m and 80 m edges apart,
    // turning 0.03 and 0.01 rad: the chord from the previous turn's last vertex.
    // The run over vertices `1..=last`, trimmed: its ends and turn.
    let trimmed = |theta: &[f64], edges: &[f64], last: usize| {
        let mut runs = vec![Run {
            first: 1,
            last,
            sign: 1.0,
            turn: 0.0,
        }];
        trim_flat_ends(&mut runs, theta, &|i| edges[i], 0.5, &FitOptions::default());
        (runs[0].first, runs[0].last, runs[0].turn)
    };
    let theta = [0.0, 0.03, 0.01, 0.2, 0.2, 0.2, 0.2, 0.0];
    let edges = [100.0, 150.0, 80.0, 20.0, 20.0, 20.0, 20.0];
    let (first, last, turn) = trimmed(&theta, &edges, 6);
    assert_eq!((first, last), (3, 6));
    assert!((turn - 0.8).abs() < 1e-12, "{turn}");
    // A turn whose end vertices, at its tangent points, turn half as much as the others:
    // all of it stays.
    let theta = [0.0, 0.1, 0.2, 0.2, 0.1, 0.0];
    let edges = [150.0, 20.0, 20.0, 20.0, 150.0];
    let (first, last, _) = trimmed(&theta, &edges, 4);
    assert_eq!((first, last), (1, 4));
}

#[test]
fn a_tight_corner_traced_every_few_metres_is_found_with_its_radius() {
    use crate::synthetic::Piece;
    // Four 90° corners of 12 m at 1 m of noise: a vertex every 6–18° is one every
    // 1.3–3.8 m, closer than thinning keeps (8 m). A turn's lines face it by the
    // direction of travel, and where no road's circle fits the bunch, the circle tangent
    // to both lines through its centroid does. Over these 40 corners that found 38 (34
    // before), with radius errors of 20 % at the median (23 %) and 70 % at worst (558 %).
    let (mut corners, mut found, mut errs) = (0, 0, Vec::new());
    for seed in 1..=10 {
        let arcs = fitted_lap(4, &[Piece::Arc(12.0, PI / 2.0)], 1.0, seed);
        corners += 4;
        let whole: Vec<f64> = arcs
            .iter()
            .filter(|a| a.turn_rad > 60f64.to_radians())
            .map(|a| a.radius_m.unwrap())
            .collect();
        found += whole.len().min(4);
        errs.extend(whole.iter().map(|r| (r - 12.0).abs() / 12.0));
    }
    errs.sort_by(f64::total_cmp);
    let median = errs[errs.len() / 2];
    let worst = errs[errs.len() - 1];
    eprintln!("found {found} of {corners}, radius error median {median:.3}, worst {worst:.3}");
    assert!(
        found * 10 >= corners * 9,
        "{found} of {corners} corners found"
    );
    assert!(
        median < 0.3 && worst < 3.0,
        "median {median:.3}, worst {worst:.3}"
    );
}

#[test]
fn a_bunched_straights_vertices_by_a_corner_are_the_corners() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 55): a corner of
    // 14.9 m turning 64.5° drawn as five vertices in 10 m, between straights of 226 m and
    // 183 m drawn as one edge each. Thinning (5 m edges) kept one of the five for the
    // turn; the four others were the straights' (two each), bunched at the corner. Each
    // line ran through two of the corner's vertices, and the turn came out 103 m, turning
    // 84° over 103 m. As the corner's own, they make it 8.7 m, turning 60° over 10 m.
    let pts = vec![
        [256.4, 98.8],
        [265.9, 100.4],
        [270.4, 99.9],
        [276.7, 97.5],
        [284.6, 93.4],
        [463.7, -74.2],
        [467.3, -75.4],
        [468.7, -77.5],
        [471.1, -76.9],
        [473.1, -76.2],
        [645.2, -10.3],
        [657.6, -3.3],
        [662.4, 1.4],
        [665.5, 5.1],
        [667.8, 12.7],
    ];
    let f = fit_at(&course(pts, false), 0.5);
    let corner = f
        .segments
        .iter()
        .find(|s| s.kind == SegmentKind::Arc && s.turn_rad > 40f64.to_radians())
        .expect("the corner is found");
    let r = corner.radius_m.unwrap();
    assert!(r > 14.9 / 2.0 && r < 14.9 * 2.0, "{corner:?}");
    assert!(corner.length_m < 2.0 * 16.7, "{corner:?}");
}

#[test]
fn a_straights_vertices_by_a_corner_are_the_corners() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 13, course 22): a 103 m arc,
    // a 329 m straight, then a corner of 12.3 m turning 28.5° drawn as three vertices
    // within 3.7 m, 7 m past the straight's last vertex. Thinning (5 m edges) kept the
    // first of the three for the turn and gave the other two to the next straight, which
    // runs on for 188 m. The turn's one vertex lay 0.9 m outside the two lines, where no
    // circle tangent to both passes: it came out a 159 m arc ending 30 m before the
    // corner. The three are too close together to fix the radius (it comes out 3–5 m),
    // but the turn is where it is and no wider than it.
    let pts = vec![
        [351.1, 5.3],
        [376.0, 17.9],
        [386.7, 24.7],
        [398.5, 37.7],
        [414.2, 62.9],
        [419.6, 79.4],
        [439.1, 198.2],
        [471.7, 419.1],
        [473.6, 425.9],
        [473.0, 426.7],
        [471.3, 428.9],
        [408.0, 605.9],
        [391.5, 653.0],
        [384.3, 667.5],
        [370.4, 683.3],
        [360.0, 691.5],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let (corner, off_m) = arc_nearest(&c, &f, [472.8, 426.8]).expect("arcs");
    assert!(off_m < 10.0, "no arc at the corner: {corner:?}");
    assert!(corner.turn_rad > 20f64.to_radians(), "{corner:?}");
    assert!(corner.length_m < 20.0, "{corner:?}");
    assert!(corner.radius_m.unwrap() < 2.0 * 12.3, "{corner:?}");
}

#[test]
fn a_chicane_half_of_two_vertices_touches_its_other_half() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 19): a 16 m
    // hairpin, a 74 m straight, then a chicane with no straight between its halves: an
    // 80 m left turning 61.5° (six vertices) and a 16.5 m right turning 38° (two vertices
    // in 2.8 m) onto a long straight. The right half was held tangent to the chord
    // through the halves' facing end vertices, which runs 8° off the tangent at the
    // inflection, and came out 5.2 m over 2.6 m. Fitted touching the left half's circle
    // instead, it is no longer squeezed.
    let pts = vec![
        [-168.3, 24.2],
        [-166.5, 21.7],
        [-164.8, 17.6],
        [-160.6, 15.6],
        [-91.5, -14.5],
        [-77.3, -18.4],
        [-64.4, -19.9],
        [-41.1, -17.8],
        [-30.2, -15.1],
        [-13.1, -5.4],
        [-4.5, -0.4],
        [-1.8, 0.4],
        [1.4, -0.3],
        [69.5, 0.5],
        [239.1, -0.4],
    ];
    let f = fit_at(&course(pts, false), 0.5);
    let right: Vec<&Segment> = f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc && s.turn_rad < 0.0)
        .collect();
    let [half] = right[..] else {
        panic!("one right-hand arc: {right:?}");
    };
    let r = half.radius_m.unwrap();
    assert!(r > 16.5 / 2.0 && r < 16.5 * 2.0, "{half:?}");
    assert!(half.length_m > 16.5 * 0.664 / 2.0, "{half:?}");
}

#[test]
fn a_chicane_half_of_one_vertex_mid_edge_from_its_partner_touches_it() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 16): a 12.7 m
    // hairpin, a 154 m straight, then a chicane with no straight between its halves: a
    // 13.5 m left turning 58° (four vertices 3–4 m apart) and a 16.1 m right turning
    // 43°, drawn as one vertex 8.8 m past the left half's last, onto a 168 m straight.
    // Taken for a straight between opposite turns, the right half was held to the chord
    // through that vertex and came out 82 m turning 6°.
    let pts = vec![
        [215.9, -322.7],
        [216.2, -319.1],
        [217.3, -319.2],
        [217.1, -314.3],
        [216.4, -312.1],
        [215.6, -310.0],
        [126.7, -183.2],
        [124.4, -179.4],
        [121.6, -178.8],
        [117.9, -176.5],
        [109.1, -176.3],
        [58.7, -135.6],
        [-27.3, -61.0],
        [-32.4, -55.5],
        [-35.9, -44.9],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let right: Vec<&Segment> = f
        .segments
        .iter()
        .filter(|s| {
            s.kind == SegmentKind::Arc
                && s.turn_rad < 0.0
                && dist(c.point_at(0.5 * (s.start_m + s.end_m)), [109.1, -176.3]) < 15.0
        })
        .collect();
    let [half] = right[..] else {
        panic!("one right-hand arc at the chicane: {right:?}");
    };
    let turn = -half.turn_rad.to_degrees();
    assert!((43.3 / 2.0..43.3 * 1.5).contains(&turn), "{half:?}");
    assert!(half.radius_m.unwrap() < 16.1 * 2.0, "{half:?}");
}

#[test]
fn a_turn_drawn_as_one_vertex_between_chords_is_centred_on_it_and_held_by_nothing() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 153): a 56 m left
    // turn, a 94.5 m straight with no vertex of its own, a 38 m left turning 26.5° drawn
    // as one vertex, a 341 m straight, and a 17 m hairpin. Both lines at the lone vertex
    // are chords through it: no circle tangent to both passes through it, and nothing
    // measures its radius. The stand-in arc was placed by a centre off both lines and
    // came out over the straight before the vertex, with a standard error of 1 %.
    let pts = vec![
        [-137.5, 69.9],
        [-135.9, 67.4],
        [-131.3, 64.5],
        [-27.0, 6.5],
        [-15.7, 2.6],
        [-10.1, 0.5],
        [1.0, 0.0],
        [105.3, 0.6],
        [342.7, 119.7],
        [418.4, 157.6],
        [421.3, 160.6],
        [422.9, 161.7],
        [424.9, 165.2],
        [425.6, 169.2],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let (lone, off_m) = arc_nearest(&c, &f, [105.3, 0.6]).expect("arcs");
    assert!(off_m < 10.0, "{lone:?}");
    let turn = lone.turn_rad.to_degrees();
    assert!((20.0..33.0).contains(&turn), "{lone:?}");
    let (r, se) = (lone.radius_m.unwrap(), lone.radius_se_m.unwrap());
    assert!(se >= r, "{lone:?}");
}

#[test]
fn a_one_vertex_turn_stands_in_on_its_own_edges_and_leaves_its_neighbour_whole() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 17, course 288): a 223 m
    // straight drawn as one 171 m edge, then a chicane with no straight between its
    // halves, a 14.9 m left turning 40° (two vertices 3.4 m apart) and an 18 m right
    // turning 39° (one vertex 13.4 m on), then a 247 m straight drawn as one 250 m
    // edge. No circle fits the lone right-hand vertex between its chords: its stand-in
    // took the path over the turn, 134 m, over its 24° for a radius of 321 m, reached
    // 68 m back along the chord, and the left half inside that reach was squeezed to
    // nothing: the chicane came out as one right-hand turn of 15°.
    let pts = vec![
        [607.70, 0.39],
        [631.55, 21.42],
        [656.59, 45.69],
        [781.29, 163.15],
        [782.57, 166.26],
        [787.52, 178.74],
        [966.65, 353.91],
        [982.03, 365.99],
        [998.97, 372.87],
    ];
    let at = crate::course::polyline_length(&pts[..6], false);
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let (left, off_left) = arc_nearest(&c, &f, [782.0, 164.7]).expect("arcs");
    assert!(
        off_left < 10.0 && left.direction == Direction::Left,
        "{:#?}",
        f.segments
    );
    let lone = [787.52, 178.74];
    let (right, off_right) = arc_nearest(&c, &f, lone).expect("arcs");
    assert!(
        off_right < 10.0 && right.direction == Direction::Right,
        "{:#?}",
        f.segments
    );
    assert!(right.radius_se_m >= right.radius_m, "a stand-in: {right:?}");
    // Its tangent points lie on its own half of the edge back to the left half (from
    // the half's first vertex: the second, 3.4 m on, is thinned out for finding turns).
    let edge_back = dist([781.29, 163.15], lone);
    assert!(right.start_m >= at - 0.5 * edge_back - 1e-6, "{right:?}");
    assert!(left.end_m <= right.start_m + 1e-6, "{left:?} {right:?}");
}

#[test]
fn a_straights_vertex_that_turns_a_degree_on_long_edges_does_not_join_two_turns() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 11, course 22): a 211 m arc,
    // a 250 m straight drawn with two vertices that turn 1–2° on edges of 120 m
    // (significant at that length), and a 24 m corner turning 33° drawn with two
    // vertices 4.6 m apart. The straight's vertices joined arc and corner into one turn,
    // whose second circle spanned straight and corner: 474 m over 372 m, 7.8 m rms.
    let pts = vec![
        [214.3, 793.9],
        [136.3, 850.7],
        [89.8, 880.4],
        [52.1, 895.3],
        [27.1, 900.1],
        [4.3, 903.5],
        [-45.3, 898.3],
        [-94.3, 881.4],
        [-146.4, 846.8],
        [-174.3, 816.3],
        [-188.3, 793.0],
        [-208.3, 746.5],
        [-251.4, 635.6],
        [-297.2, 509.6],
        [-298.1, 505.1],
        [-239.5, 229.8],
        [-214.9, 116.3],
        [-188.8, -8.4],
        [-184.0, -27.1],
        [-180.8, -33.9],
    ];
    let f = fit_at(&course(pts, false), 0.5);
    let arcs: Vec<&Segment> = f
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Arc)
        .collect();
    assert_eq!(arcs.len(), 2, "{arcs:?}");
    let corner = arcs[1];
    let turn = corner.turn_rad.to_degrees();
    assert!((25.0..45.0).contains(&turn), "{corner:?}");
    assert!(corner.length_m < 100.0, "{corner:?}");
    // The arc before it keeps its radius.
    assert!(
        (arcs[0].radius_m.unwrap() - 211.0).abs() < 20.0,
        "{:?}",
        arcs[0]
    );
}

#[test]
fn a_turn_between_chords_is_not_squeezed_to_its_end_vertices() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 134): a 94.2 m
    // left turning 71.6° over 118 m, drawn as three vertices over its middle 52 m. The
    // straight before it has no vertex of its own and the one after it one, so both its
    // lines are chords through its end vertices, which lie on the arc past its tangent
    // points. Held tangent to the chords there, the arc was squeezed between them.
    let pts = vec![
        [0.63, -0.08],
        [277.52, -0.35],
        [322.89, 0.93],
        [332.35, 2.97],
        [348.27, 7.82],
        [541.88, -5.61],
        [562.45, 7.46],
        [581.66, 27.56],
        [648.30, 158.28],
        [726.08, 312.67],
        [731.35, 324.72],
        [734.79, 346.47],
        [733.45, 370.28],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let turn = f
        .segments
        .iter()
        .find(|s| {
            s.kind == SegmentKind::Arc
                && dist(c.point_at(0.5 * (s.start_m + s.end_m)), [562.5, 7.5]) < 30.0
        })
        .unwrap_or_else(|| panic!("no arc at the turn: {:?}", f.segments));
    // It was 60.4 ± 9.9 m, its vertices 1.4 m off it at RMS; now 82.5 ± 11.0 m, within
    // the noise of them.
    let (r, se) = (turn.radius_m.unwrap(), turn.radius_se_m.unwrap());
    assert!((r - 94.25).abs() <= 1.96 * se, "{turn:?}");
    assert!(turn.rms_m < 1.5 * 0.5, "{turn:?}");
}

#[test]
fn a_compound_turn_of_few_vertices_is_split_as_one_curve() {
    use crate::synthetic::Piece;
    // A lap of four corners, each 49° at 22 m then 41° at 54 m: a hand trace draws each
    // arc as three or four vertices, too few for two circles fitted each on its own
    // (they split 7 of the 40 corners so; the pair 25, at 0.95 and 1.01 of the radii).
    let corner = [
        Piece::Arc(22.0, 49f64.to_radians()),
        Piece::Arc(54.0, 41f64.to_radians()),
    ];
    let (mut corners, mut tight, mut wide) = (0, Vec::new(), Vec::new());
    for seed in 1..=10 {
        let arcs = fitted_lap(4, &corner, 0.5, seed);
        corners += 4;
        // A split corner: two arcs that turn 90° together, the tighter first.
        for p in arcs.windows(2) {
            let (a, b) = (p[0].radius_m.unwrap(), p[1].radius_m.unwrap());
            let turn = (p[0].turn_rad + p[1].turn_rad).to_degrees();
            if a < b && (turn - 90.0).abs() < 10.0 {
                tight.push(a / 22.0);
                wide.push(b / 54.0);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let split = tight.len();
    assert!(
        split * 10 >= corners * 6,
        "{split} of {corners} corners split"
    );
    let (t, w) = (median(&mut tight), median(&mut wide));
    eprintln!("split {split} of {corners}: {t} {w}");
    assert!((t - 1.0).abs() < 0.1 && (w - 1.0).abs() < 0.1, "{t} {w}");
}

#[test]
fn a_logged_corner_that_tightens_is_fitted_within_its_noise_and_keeps_its_loss() {
    use crate::mileage::{mileage_loss, LossModel};
    use crate::synthetic::{logged, Piece};
    use crate::weights::Weights;
    // Three corners like Silesia's first: into a 50 m arc through a clothoid, tightening
    // to 20 m through another, out through a third; each turns 120°. Logged a vertex a
    // metre with 0.1 m of noise. Clothoid, arc and clothoid cannot draw it: that model
    // missed Silesia's first corner by 4.6 m rms, and these by 1.4 m; their circles
    // (each part of a split) miss by up to 0.25 m.
    let (k1, k2) = (1.0 / 50.0, 1.0 / 20.0);
    let clothoids = 30.0 * k1 / 2.0 + 15.0 * (k1 + k2) / 2.0 + 20.0 * k2 / 2.0;
    let arcs = 2.0 * PI / 3.0 - clothoids;
    let corner = [
        Piece::Transition(30.0, 0.0, k1),
        Piece::Arc(50.0, 0.5 * arcs),
        Piece::Transition(15.0, k1, k2),
        Piece::Arc(20.0, 0.5 * arcs),
        Piece::Transition(20.0, k2, 0.0),
    ];
    let noise_m = 0.1;
    let (chassis, linkage, energy) = crate::synthetic::benchmark_car();
    let loss = |w: &Weights| {
        mileage_loss(&chassis, &linkage, w, &energy, LossModel::Paper)
            .unwrap()
            .mpg_lost
    };
    let mut errs = Vec::new();
    for seed in 1..=5 {
        let syn = logged(
            corner_lap(3, &corner),
            1.0,
            noise_m,
            &mut crate::rng::Rng::new(seed),
        );
        let f = fit_at(&course(syn.trace_xy.clone(), true), noise_m);
        for s in f
            .segments
            .iter()
            .filter(|s| s.kind != SegmentKind::Straight)
        {
            assert!(s.rms_m < 3.0 * noise_m, "seed {seed}: {s:?}");
        }
        let truth = Weights::from_rows(syn.true_rows.iter().copied()).unwrap();
        let fitted = Weights::from_fit(&f).unwrap();
        errs.push((loss(&fitted) / loss(&truth) - 1.0).abs());
    }
    errs.sort_by(f64::total_cmp);
    assert!(errs[2] < 0.10, "|mileage error| by seed, sorted: {errs:?}");
}

#[test]
fn a_corner_whose_vertices_zigzag_is_fitted_turning_its_own_way() {
    // Six vertices of a 14.8 m corner turning 60° left, traced at 0.5 m of noise (a
    // synthetic lap's: seed 7, course 250), between long straights. Taubin's circle
    // through its zigzagging vertices is 3 m, and the fit from there stayed a 3.2 m
    // circle 1.9 m rms off them that turned 66° the other way.
    let pts = vec![
        [-108.77, 341.65],
        [-358.32, 329.03],
        [-365.45, 327.15],
        [-367.88, 326.33],
        [-370.88, 325.19],
        [-564.79, 119.89],
        [-570.45, 114.89],
        [-574.51, 111.18],
        [-574.82, 106.98],
        [-574.44, 105.25],
        [-574.89, 101.00],
        [-514.43, -91.39],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let (arc, off_m) = arc_nearest(&c, &f, [-574.0, 108.0]).expect("an arc");
    let r = arc.radius_m.expect("arcs have a radius");
    assert!(off_m < 10.0, "the arc lies {off_m:.1} m from the corner");
    assert!(arc.direction == Direction::Left, "{arc:?}");
    assert!(
        (40.0..80.0).contains(&arc.turn_rad.to_degrees()),
        "turns {:.1}°",
        arc.turn_rad.to_degrees()
    );
    assert!((10.0..20.0).contains(&r), "radius {r:.2} m for 14.8 m");
}

#[test]
fn an_arc_in_a_corner_whose_vertices_scatter_turns_its_own_way() {
    // Five vertices of a 12.3 m corner turning 63° left, traced at 1 m of noise (a
    // synthetic lap's: seed 11, course 65). The fit is a 3.6 m circle; the trace's
    // points at its ends, seen from its centre, swept the other way (−88°).
    let pts = vec![
        [133.76, 623.22],
        [0.74, 755.45],
        [-71.39, 825.88],
        [-73.23, 826.38],
        [-78.49, 825.46],
        [-78.86, 828.85],
        [-80.89, 828.72],
        [-252.48, 772.02],
        [-290.73, 759.67],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 1.0);
    let (arc, off_m) = arc_nearest(&c, &f, [-77.0, 827.0]).expect("an arc");
    assert!(off_m < 10.0, "the arc lies {off_m:.1} m from the corner");
    assert!(arc.direction == Direction::Left, "{arc:?}");
    let turn_deg = arc.turn_rad.to_degrees();
    assert!((30.0..90.0).contains(&turn_deg), "turns {turn_deg:.1}°");
    let r = arc.radius_m.expect("arcs have a radius");
    let by_length_deg = (arc.length_m / r).to_degrees();
    assert!(
        (turn_deg - by_length_deg).abs() < 1.0,
        "{turn_deg:.1}° over {by_length_deg:.1}°"
    );
}

#[test]
fn a_straight_drawn_as_one_edge_inside_a_run_splits_it() {
    // From a synthetic hand trace at 1 m of noise (seed 7, course 120): a 107 m and
    // 250 m compound left turn, a 123 m straight drawn as one 125 m edge, and a 190 m
    // left turn. The vertices at the long edge's ends turn 9.3° and 4.8°, which noise
    // of 1 m on its 45 m neighbours cannot tell from a turn on its own, and the run
    // spanned all three arcs; across an arc of their neighbours' curvature the two would
    // turn 37°.
    let theta_deg = [
        0.0, 2.02, 4.19, 25.33, 13.43, 7.98, 18.13, 11.03, 14.39, 11.46, 10.09, 8.20, 12.00, 6.75,
        9.33, 4.78, 11.89, 15.06, 16.08, 11.80, 9.13, 4.62, 0.0,
    ];
    let edges = [
        154.8, 49.7, 20.9, 27.8, 26.7, 26.3, 24.4, 48.8, 54.7, 45.4, 50.2, 33.5, 46.0, 45.2, 125.0,
        43.9, 37.0, 56.6, 35.5, 60.1, 14.6, 163.1,
    ];
    let runs = runs_of_trace(&theta_deg, &edges, 1.0);
    let before = runs.iter().position(|r| r.last == 14);
    assert!(before.is_some_and(|k| runs[k + 1].first == 15), "{runs:?}");
}

#[test]
fn a_chicane_whose_halves_have_as_many_vertices_refits_one_touching_the_other() {
    // Part of a synthetic hand trace at 0.5 m of noise (seed 7, course 7): a 46.6 m
    // right turning 35° (two vertices), then with no straight between a 27.0 m left
    // turning 32° (two vertices 3.2 m apart) onto a 46.5 m straight. Each half held
    // tangent to the chord between them, the left came out 4.9 m over 3 m of arc; the
    // halves drawn alike, neither had been refitted touching the other.
    let pts = vec![
        [-605.5, 133.3],
        [-536.7, 41.1],
        [-516.4, 25.0],
        [-466.3, -1.5],
        [-413.1, -9.2],
        [-377.2, -9.7],
        [-269.8, -2.6],
        [-32.4, 11.2],
        [-21.9, 8.4],
        [-2.8, 0.0],
        [0.3, 0.6],
        [68.3, 2.8],
        [88.0, 12.0],
        [98.0, 19.9],
        [111.1, 37.4],
        [118.9, 52.2],
    ];
    let c = course(pts, false);
    let f = fit_at(&c, 0.5);
    let (half, off_m) = arc_nearest(&c, &f, [-2.8, 0.0]).expect("arcs");
    assert!(
        off_m < 15.0 && half.turn_rad > 0.0,
        "{half:?}, {off_m:.1} m off"
    );
    let r = half.radius_m.unwrap();
    assert!(r > 27.0 / 2.0 && r < 27.0 * 2.0, "{half:?}");
}

/// A segment of `kind` from `start_m`, `length_m` long, turning `turn_deg`; an arc's
/// radius and its standard error in `arc`, metres.
fn seg(
    kind: SegmentKind,
    start_m: f64,
    length_m: f64,
    turn_deg: f64,
    arc: Option<(f64, f64)>,
) -> Segment {
    Segment {
        index: 0,
        kind,
        direction: Direction::Left,
        radius_m: arc.map(|a| a.0),
        radius_se_m: arc.map(|a| a.1),
        centre: arc.map(|_| [0.0, 0.0]),
        length_m,
        turn_rad: turn_deg.to_radians(),
        start_m,
        end_m: start_m + length_m,
        rms_m: 0.1,
        pose: None,
    }
}

#[test]
fn a_small_arc_its_vertices_do_not_hold_is_straight_on_a_hand_trace_or_alone() {
    // As in a synthetic lap at 1 m of noise (seed 7, course 120): a 9.4 m arc, 1.2 m
    // long, turning 7°, with a standard error of 2.8·10⁷ m, on a straight.
    let lap = |arc: Segment| {
        let end = arc.end_m;
        vec![
            seg(SegmentKind::Straight, 0.0, 100.0, 0.5, None),
            arc,
            seg(SegmentKind::Straight, end, 100.0, -0.5, None),
        ]
    };
    let options = FitOptions::default();
    let unheld = seg(SegmentKind::Arc, 100.0, 1.2, 7.2, Some((9.4, 2.8e7)));
    let merged = merge_degenerate(lap(unheld.clone()), &options, true);
    assert_eq!(merged.len(), 1, "{merged:?}");
    assert_eq!(merged[0].kind, SegmentKind::Straight);
    assert!((merged[0].length_m - 201.2).abs() < 1e-9);
    assert!((merged[0].turn_rad - 7.2_f64.to_radians()).abs() < 1e-12);
    // So it is on a dense trace, with nothing but straights either side ...
    assert_eq!(
        merge_degenerate(lap(unheld.clone()), &options, false).len(),
        1
    );
    // ... but next to another arc it is part of a split turn there: kept.
    let split = vec![
        seg(SegmentKind::Straight, 0.0, 100.0, 0.5, None),
        unheld,
        seg(SegmentKind::Arc, 101.2, 30.0, 40.0, Some((43.0, 2.0))),
        seg(SegmentKind::Straight, 131.2, 100.0, -0.5, None),
    ];
    assert_eq!(merge_degenerate(split.clone(), &options, false).len(), 4);
    assert_eq!(merge_degenerate(split, &options, true).len(), 3);
    // Kept: one its vertices hold, one turning the minimum, and one whose length over
    // radius turns far more than its ends deflect.
    for kept in [
        seg(SegmentKind::Arc, 100.0, 1.2, 7.2, Some((9.4, 9.0))),
        seg(SegmentKind::Arc, 100.0, 40.0, 10.5, Some((200.0, 300.0))),
        seg(SegmentKind::Arc, 100.0, 8.0, 7.2, Some((7.4, 17.3))),
    ] {
        let merged = merge_degenerate(lap(kept.clone()), &options, true);
        assert_eq!(merged.len(), 3, "{kept:?} merged: {merged:?}");
    }
}

#[test]
fn a_gentle_bend_drawn_as_one_vertex_is_no_tighter_than_its_vertices_draw() {
    // Imola's start line (`it-1953` of the F1 traces, in metres): a bend of 11° at one
    // vertex, between edges of 33 and 209 m. The vertex lies 4 cm from where its lines
    // meet, so the circle through it tangent to both is 7.6 m, and nothing holds that:
    // the vertices draw 614 m (the circle through it and its neighbours), and a 330 m
    // circle, tangent at the neighbouring vertex, misses it by 1.6 m.
    let pts = vec![
        [528.72, 363.27],
        [247.80, 363.92],
        [215.10, 364.36],
        [11.12, 408.03],
        [-61.68, 415.70],
        [-104.10, 416.14],
        [-316.93, 397.15],
    ];
    let drawn_m = circle::circumradius(pts[1], pts[2], pts[3]);
    let heading = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
    let turn = wrap(heading(pts[2], pts[3]) - heading(pts[1], pts[2])).abs();
    // The largest circle tangent to both edges on them.
    let on_edges_m = dist(pts[1], pts[2]) / (0.5 * turn).tan();
    let c = course(pts.clone(), false);
    let f = fit_at(&c, 1.0);
    let (bend, off_m) = arc_nearest(&c, &f, pts[2]).expect("arcs");
    assert!(off_m < 10.0, "{:#?}", f.segments);
    let r = bend.radius_m.unwrap();
    assert!(
        r >= 0.99 * drawn_m.min(on_edges_m) && r <= drawn_m,
        "{r} m where the vertices draw {drawn_m} m ({on_edges_m} m on its edges): {:#?}",
        f.segments
    );
    assert!(bend.radius_se_m.unwrap() >= r, "held by nothing: {bend:?}");
    // A corner whose vertex holds its radius keeps it (the circle through it and its
    // neighbours is ten times as wide): one vertex at the apex of a 15 m circle turning
    // 60° between the lines it is tangent to, edges of 150 m.
    let (apex_r, half) = (15.0, 30f64.to_radians());
    let inset = apex_r / half.cos() - apex_r;
    let bisector = [(4.0 * half).cos(), (4.0 * half).sin()];
    let out = [(2.0 * half).cos(), (2.0 * half).sin()];
    let corner = vec![
        [-300.0, 0.0],
        [-150.0, 0.0],
        [inset * bisector[0], inset * bisector[1]],
        [150.0 * out[0], 150.0 * out[1]],
        [300.0 * out[0], 300.0 * out[1]],
    ];
    let c = course(corner.clone(), false);
    let f = fit_at(&c, 1.0);
    let (apex, _) = arc_nearest(&c, &f, corner[2]).expect("arcs");
    let r = apex.radius_m.unwrap();
    assert!((r - apex_r).abs() < 1.0, "{apex:?}");
}

#[test]
fn a_hand_traced_turn_split_on_a_sample_is_split_again_on_all_its_own_vertices() {
    // A 43 m arc turning 68° (six vertices), a 95 m one turning 53° (four), a 43 m
    // straight drawn as one edge, and a 32 m arc turning 164° (sixteen): one run of 27
    // vertices, which the split searches on every other one. Each piece is (radius, or
    // a straight's length, turn, vertices), each vertex a chord further on.
    let mut pts = Vec::new();
    let (mut p, mut h) = ([0.0f64, 0.0], 0.0f64);
    for (r, turn_deg, n) in [
        (43.0, 68.0, 6),
        (95.0, 53.0, 4),
        (43.0, 0.0, 1),
        (32.0, 164.0, 16),
    ] {
        let dh = f64::to_radians(turn_deg) / n as f64;
        let chord = if dh == 0.0 {
            r
        } else {
            2.0 * r * (0.5 * dh).sin()
        };
        for _ in 0..n {
            let mid = h + 0.5 * dh;
            p = [p[0] + chord * mid.cos(), p[1] + chord * mid.sin()];
            h += dh;
            pts.push(p);
        }
    }
    assert_eq!(pts.len(), 27);
    let start = circle::taubin(&pts).unwrap();
    let one = circle::geometric(&pts, &[], start).unwrap();
    let radii = |hand: bool| -> Vec<f64> {
        let (parts, _) =
            split_sampled(&pts, None, None, &one, 0.5, SPLIT_POINTS, SPLIT_DEPTH, hand);
        parts.unwrap().iter().map(|q| q.circle.radius_m).collect()
    };
    let near = |radii: &[f64], r: f64| radii.iter().any(|x| (x - r).abs() < 0.1 * r);
    let hand = radii(true);
    assert!(
        near(&hand, 43.0) && near(&hand, 95.0) && near(&hand, 32.0),
        "{hand:?}"
    );
    // On the sample alone the compound keeps one circle.
    let sampled = radii(false);
    assert!(
        !(near(&sampled, 43.0) && near(&sampled, 95.0)),
        "{sampled:?}"
    );
}

/// A synthetic lap at 2 m of noise (seed 7, lap 152 of `fit-accuracy`), its vertices to
/// the centimetre: a 41 m arc turning 84° drawn by eight vertices, between a straight of
/// two vertices and one drawn as a single 239 m chord. The exit line, fitted to the
/// next straight's vertices bunched at its far end, passes 74 m from the turn's last
/// vertex and is held with a weight of 0.015; the circle the vertices fit (41.1 m,
/// 0.86 m rms) has its centre 31 m beyond it. That circle was rejected as outside its
/// lines, and a 15 m stand-in took the turn.
const WEAK_EXIT_LINE_LAP: [[f64; 2]; 42] = [
    [1.55, 0.34],
    [168.30, 4.20],
    [385.41, -0.23],
    [494.23, 0.31],
    [495.85, 1.59],
    [505.23, 3.44],
    [505.98, 7.45],
    [508.39, 16.60],
    [510.30, 15.29],
    [527.92, 173.31],
    [536.50, 248.59],
    [537.23, 264.93],
    [537.92, 272.80],
    [535.39, 288.01],
    [534.57, 291.31],
    [526.91, 299.29],
    [519.38, 307.48],
    [512.38, 310.00],
    [507.96, 314.00],
    [502.42, 312.55],
    [263.43, 307.68],
    [256.36, 307.43],
    [245.35, 309.30],
    [236.88, 311.32],
    [224.89, 318.76],
    [214.07, 325.88],
    [212.46, 325.23],
    [206.95, 324.53],
    [159.56, 322.20],
    [154.14, 318.71],
    [140.02, 314.47],
    [130.05, 302.73],
    [116.30, 299.23],
    [-5.70, 70.28],
    [-25.46, 33.26],
    [-24.29, 27.75],
    [-26.86, 20.37],
    [-21.85, 14.70],
    [-18.64, 10.20],
    [-18.16, 8.04],
    [-8.93, 3.12],
    [-5.55, 1.99],
];

#[test]
fn a_circle_beyond_a_line_its_trace_barely_holds_is_kept_and_ends_where_it_runs_parallel_to_it() {
    let c = course(WEAK_EXIT_LINE_LAP.to_vec(), true);
    let f = fit_at(&c, 2.0);
    // The true arc's middle, 42° round it (the benchmark finds it within 31 m).
    let (arc, off) = arc_nearest(&c, &f, [527.8, 299.7]).expect("arcs");
    let r = arc.radius_m.expect("an arc has a radius");
    assert!(
        off < 15.0 && (r - 41.17).abs() < 0.15 * 41.17,
        "{arc:?} {off} m off"
    );
    assert!(arc.holds_radius(), "{arc:?}");
    // It turns most of its 84° (its extent at the weak line is where it heads along it).
    assert!(arc.turn_rad.to_degrees() > 60.0, "{arc:?}");
}

#[test]
fn a_laps_segments_turn_through_one_whole_turn_and_its_straights_through_little() {
    use crate::synthetic::{logged, trace, Piece};
    // Four 50 m corners with 200 m straights between, logged a vertex every 5 m at 2 m
    // of noise (where the sum of the polyline's own heading changes over a straight
    // wound up whole turns) and traced by hand at 1 m.
    let pieces = corner_lap(4, &[Piece::Arc(50.0, PI / 2.0)]);
    for seed in 1..=4 {
        let mut rng = crate::rng::Rng::new(seed);
        for (xy, noise_m) in [
            (logged(pieces.clone(), 5.0, 2.0, &mut rng).trace_xy, 2.0),
            (trace(pieces.clone(), 1.0, &mut rng).trace_xy, 1.0),
        ] {
            let options = FitOptions {
                noise_m,
                ..FitOptions::default()
            };
            let (f, _, _) = fit_measured(&course(xy, true), &options, None);
            let s = &f.segments;
            // No two curves meet, where a kink between them would turn in no segment.
            let curved = |k: usize| s[k % s.len()].kind != SegmentKind::Straight;
            assert!(
                (0..s.len()).all(|k| !(curved(k) && curved(k + 1))),
                "seed {seed}: {s:#?}"
            );
            let total_deg: f64 = s.iter().map(|g| g.turn_rad.to_degrees()).sum();
            assert!(
                (total_deg - 360.0).abs() < 1e-6,
                "seed {seed}: {total_deg}°"
            );
            for g in s.iter().filter(|g| g.kind == SegmentKind::Straight) {
                assert!(g.turn_rad.to_degrees().abs() < 10.0, "seed {seed}: {g:?}");
            }
        }
    }
}

#[test]
fn a_transition_takes_its_headings_from_its_own_arc_though_another_touches_it() {
    // Along the x axis, so each arc, centred due north of where it starts, starts
    // heading east and turns left by its length over its radius.
    let w = Work::new(&course(
        vec![[0.0, 0.0], [500.0, 0.0], [1000.0, 0.0]],
        false,
    ));
    let arc = |start_m: f64, length_m: f64, r: f64| {
        let mut s = seg(
            SegmentKind::Arc,
            start_m,
            length_m,
            (length_m / r).to_degrees(),
            Some((r, 1.0)),
        );
        s.centre = Some([start_m, r]);
        s
    };
    // An 80 m arc's exit clothoid, turning 3°, then straight into a 40 m arc.
    let segs = vec![
        seg(SegmentKind::Straight, 0.0, 100.0, 0.0, None),
        arc(100.0, 30.0, 80.0),
        seg(SegmentKind::Transition, 130.0, 10.0, 3.0, Some((80.0, 1.0))),
        arc(140.0, 20.0, 40.0),
        seg(SegmentKind::Straight, 160.0, 100.0, 0.0, None),
    ];
    let heads = curved_headings(&segs, &w);
    let (own_in, own_out) = heads[1].expect("an arc has headings");
    assert!(own_in.abs() < 1e-12 && (own_out - 30.0 / 80.0).abs() < 1e-12);
    let (t_in, t_out) = heads[2].expect("a transition has headings");
    assert!((t_in - own_out).abs() < 1e-12, "{t_in} against {own_out}");
    assert!((t_out - own_out - 3f64.to_radians()).abs() < 1e-12);
}

#[test]
fn a_chicanes_first_arc_ends_before_the_second_halfs_vertex() {
    // A chicane from a synthetic hand trace at 0.5 m of noise (seed 7, lap 201): an 80 m
    // left turning 25° (the vertices at 20 and 13 m edges) and a 23 m right turning 37°
    // drawn as one vertex that turns 40° (then two 4 and 5 m on), between straights of
    // 352 and 217 m. The left's arc, held tangent to the chord through the halves' end
    // vertices, reached 7 m past the right's vertex, and overlapping arcs met halfway
    // between where each claimed to end: the right kept 1 m and joined the straights.
    let pts = vec![
        [0.0, 0.0],
        [152.77, 1.05],
        [350.18, 0.70],
        [369.87, 3.92],
        [382.85, 7.06],
        [389.96, 11.07],
        [393.41, 10.44],
        [398.69, 9.48],
        [533.70, -17.55],
        [611.71, -34.64],
    ];
    let c = course(pts.clone(), false);
    let f = fit_at(&c, 0.5);
    let s_at = |i: usize| crate::course::polyline_length(&pts[..=i], false);
    let (right, _) = arc_nearest(&c, &f, pts[5]).expect("an arc");
    assert!(right.turn_rad < -20f64.to_radians(), "{:?}", f.segments);
    // The left arc ends by the right's vertex, and the right starts after the left's
    // last vertex.
    let left = &f.segments[right.index - 1];
    assert_eq!(left.kind, SegmentKind::Arc, "{:?}", f.segments);
    assert!(left.turn_rad > 20f64.to_radians(), "{:?}", f.segments);
    assert!(left.end_m <= s_at(5) + 1e-9, "{:?}", f.segments);
    assert!(right.start_m >= s_at(4) - 1e-9, "{:?}", f.segments);
}
