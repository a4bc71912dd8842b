use super::*;
use crate::humanoid::sim::seen_part;

#[test]
fn line_jacobians_match_finite_differences() {
    let lines = field_lines(&FieldDims::default());
    for pose in [[1.0, -2.0, 0.3], [-3.0, 1.5, -2.8], [0.4, 0.2, 1.9]] {
        for l in &lines {
            let h = jacobian(&pose, l);
            for k in 0..3 {
                let e = 1e-6;
                let (mut a, mut b) = (pose, pose);
                a[k] += e;
                b[k] -= e;
                let (ma, mb) = (measure(&a, l), measure(&b, l));
                let drho = (ma.rho - mb.rho) / (2.0 * e);
                let dalpha = wrap_angle(ma.alpha - mb.alpha) / (2.0 * e);
                assert!(
                    (drho - h[(0, k)]).abs() < 1e-6 && (dalpha - h[(1, k)]).abs() < 1e-6,
                    "{pose:?} {l:?} {k}"
                );
            }
        }
    }
}

/// A line fixes the distance to it and the heading, not the position along it.
#[test]
fn a_line_update_corrects_across_the_line_only() {
    let lines = field_lines(&FieldDims::default());
    let truth: Pose = [1.0, 2.0, 0.2];
    let mut g = Gaussian::new(
        Vector::<3>::new(1.3, 2.4, 0.3),
        Matrix::<3, 3>::from_diagonal(&Vector::<3>::new(0.25, 0.25, 0.05)),
    );
    // The top touchline (y = 3) seen exactly.
    let z = measure(&truth, &lines[0]);
    let r = Matrix::<2, 2>::from_diagonal(&Vector::<2>::new(1e-4, 1e-4));
    assert!(update(&mut g, &lines, &z, &r, 11.8));
    assert!((g.mean[1] - truth[1]).abs() < 0.02 && wrap_angle(g.mean[2] - truth[2]).abs() < 0.02);
    assert!((g.mean[0] - 1.3).abs() < 1e-6, "x is not observed by a line along x");
}

/// A segment's line agrees with [`measure`] of the field line it lies on.
#[test]
fn a_segment_gives_its_lines_normal_form() {
    let lines = field_lines(&FieldDims::default());
    let pose: Pose = [0.7, -1.2, 2.3];
    for l in &lines {
        if let Some(s) = seen_part(&pose, l, pose[2], 1.5, 30.0) {
            let (z, m) = (s.line(), measure(&pose, l));
            assert!((z.rho - m.rho).abs() < 1e-9 && wrap_angle(z.alpha - m.alpha).abs() < 1e-9, "{l:?}");
        }
    }
}

fn seg_at(deg: f64, len: f64) -> SegmentPercept {
    let (s, c) = libm::sincos(deg.to_radians());
    SegmentPercept { a: [1.0, 0.5], b: [1.0 + len * c, 0.5 + len * s] }
}

#[test]
fn the_main_direction_folds_quadrants_and_wraps_at_ninety_degrees() {
    let tol = 5f64.to_radians();
    let d =
        main_direction(&[seg_at(25.0, 1.0), seg_at(115.0, 1.0), seg_at(203.0, 1.0), seg_at(297.0, 1.0)], tol)
            .unwrap();
    assert!((d.to_degrees() - 25.0).abs() < 0.01, "{}", d.to_degrees());
    // 89° and 91° (which folds to 1°) average to 0°, not 45°; a sporadic outlier at 50°
    // does not move it.
    let d = main_direction(&[seg_at(89.0, 1.0), seg_at(91.0, 1.0), seg_at(50.0, 0.5)], tol).unwrap();
    assert!(circ_dist(d, 0.0, FRAC_PI_2).to_degrees() < 0.01, "{}", d.to_degrees());
    assert_eq!(main_direction(&[], tol), None);
}

/// What the robot sees of the field's lines within 3 m in front of it, exactly.
fn seen(pose: &Pose) -> Vec<(SegmentPercept, usize)> {
    let lines = field_lines(&FieldDims::default());
    (0..lines.len())
        .filter_map(|j| seen_part(pose, &lines[j], pose[2], 0.9, 3.0).map(|s| (s, j)))
        .filter(|(s, _)| s.length() > 0.3)
        .collect()
}

/// The naive enumeration app. A improves on: every assignment, each checked in full.
fn naive(
    segs: &[SegmentPercept],
    lines: &[FieldLine],
    tol: &MatchTolerance,
) -> Vec<(i64, Vec<Option<usize>>)> {
    let dims = FieldDims::default();
    let main = main_direction(segs, tol.angle).unwrap();
    let mut out = Vec::new();
    // The pose comes from the longest segment along each axis, as in the search.
    let mut by_length: Vec<usize> = (0..segs.len()).collect();
    by_length.sort_by(|&a, &b| segs[b].length().total_cmp(&segs[a].length()));
    for i in 0..4 {
        let theta = wrap_angle(i as f64 * FRAC_PI_2 - main);
        let n = segs.len();
        let mut idx = alloc::vec![0usize; n];
        'all: loop {
            // Every segment on every line, the pose from two perpendicular ones.
            let asg: Vec<usize> = idx.clone();
            let turned: Vec<[[f64; 2]; 2]> = segs.iter().map(|s| s.on_field(&[0.0, 0.0, theta])).collect();
            let mut pose = [f64::NAN, f64::NAN, theta];
            let mut consistent = true;
            for &k in &by_length {
                let l = &lines[asg[k]];
                let nax = l.normal_axis();
                let v = l.c - 0.5 * (turned[k][0][nax] + turned[k][1][nax]);
                if pose[nax].is_nan() {
                    pose[nax] = v;
                }
                consistent &=
                    circ_dist(segs[k].direction() + theta, if nax == 1 { 0.0 } else { FRAC_PI_2 }, PI)
                        <= tol.angle;
            }
            if consistent && !pose[0].is_nan() && !pose[1].is_nan() {
                let on = pose[0].abs() <= dims.length / 2.0 + 0.7 && pose[1].abs() <= dims.width / 2.0 + 0.7;
                let fits = (0..n).all(|k| {
                    let l = &lines[asg[k]];
                    let (nn, a) = (l.normal_axis(), 1 - l.normal_axis());
                    segs[k].on_field(&pose).iter().zip([segs[k].a, segs[k].b]).all(|(p, r)| {
                        let e = tol.at(r);
                        (p[nn] - l.c).abs() <= e && p[a] >= l.extent.0 - e && p[a] <= l.extent.1 + e
                    })
                });
                if on && fits {
                    out.push((i, asg.iter().map(|&j| Some(j)).collect()));
                }
            }
            for k in (0..n).rev() {
                idx[k] += 1;
                if idx[k] < lines.len() {
                    continue 'all;
                }
                idx[k] = 0;
            }
            break;
        }
    }
    out
}

/// Correspondence enumeration: at poses all over the field, the exact segments in view
/// give the true pose among the matches, with the true lines; and the skipping search finds
/// exactly what the naive enumeration of every assignment finds, with fewer checks.
#[test]
fn the_enumeration_finds_the_truth_and_equals_the_naive_one() {
    let dims = FieldDims::default();
    let lines = field_lines(&dims);
    let tol = MatchTolerance::default();
    let (mut tried, mut compared) = (0, 0);
    for k in 0..60 {
        let pose: Pose = [
            -4.4 + 8.8 * ((k * 37 % 60) as f64 / 60.0),
            -2.9 + 5.8 * ((k * 23 % 60) as f64 / 60.0),
            wrap_angle(k as f64 * 0.77),
        ];
        let seen = seen(&pose);
        if seen.is_empty() {
            continue;
        }
        tried += 1;
        let segs: Vec<SegmentPercept> = seen.iter().map(|s| s.0).collect();
        let m = consistent_correspondences(&segs, &lines, &dims, 0.7, &tol);
        let truth_lines: Vec<Option<usize>> = seen.iter().map(|s| Some(s.1)).collect();
        // The true lines, at the true pose (the field's symmetry may give the same lines
        // at other poses too).
        let at_truth = |x: &&LineMatch| {
            let q = x.closest_to(&pose);
            x.lines == truth_lines
                && libm::hypot(q[0] - pose[0], q[1] - pose[1]) < 1e-6
                && wrap_angle(q[2] - pose[2]).abs() < 1e-6
        };
        let hit = m.matches.iter().find(at_truth).unwrap_or_else(|| panic!("{pose:?} {m:?}"));
        let perpendicular = hit.free.is_none();
        if perpendicular && segs.len() <= 4 {
            let mut a: Vec<Vec<Option<usize>>> =
                naive(&segs, &lines, &tol).into_iter().map(|x| x.1).collect();
            let mut b: Vec<Vec<Option<usize>>> = m.matches.iter().map(|x| x.lines.clone()).collect();
            a.sort();
            b.sort();
            assert_eq!(a, b, "{pose:?}");
            assert!(m.checked < 4 * lines.len().pow(segs.len() as u32), "{}", m.checked);
            compared += 1;
        }
    }
    assert!(tried > 30 && compared > 5, "{tried} {compared}");
}

/// A segment that fits no field line (the audience's board beyond the touchline, seen with
/// the touchline) makes the whole set rejected.
#[test]
fn a_false_positive_segment_rejects_the_set() {
    let dims = FieldDims::default();
    let lines = field_lines(&dims);
    let pose: Pose = [0.5, 2.2, FRAC_PI_2];
    let mut segs: Vec<SegmentPercept> = seen(&pose).into_iter().map(|s| s.0).collect();
    let tol = MatchTolerance::default();
    assert!(!consistent_correspondences(&segs, &lines, &dims, 0.7, &tol).matches.is_empty());
    // A board edge 0.9 m beyond the touchline (y = 3.9), parallel to it.
    segs.push(SegmentPercept { a: [1.7, 0.6], b: [1.7, -0.6] });
    let m = consistent_correspondences(&segs, &lines, &dims, 0.7, &tol);
    assert!(m.matches.is_empty(), "{m:?}");
}

/// Parallel segments fix the coordinate across them and an interval along them.
#[test]
fn parallel_segments_give_an_interval_along_the_lines() {
    let dims = FieldDims::default();
    let lines = field_lines(&dims);
    // Looking along the halfway line, from the side.
    let pose: Pose = [0.6, -1.0, 0.0];
    let segs = [seen_part(&pose, &lines[4], FRAC_PI_2, 0.4, 2.0).unwrap()];
    let m = consistent_correspondences(&segs, &lines, &dims, 0.7, &MatchTolerance::default());
    let hit = m.matches.iter().find(|x| x.lines == [Some(4)]).unwrap();
    let (axis, lo, hi) = hit.free.unwrap();
    assert_eq!(axis, 1);
    assert!(lo <= pose[1] && pose[1] <= hi && hi - lo > 1.0, "{hit:?}");
    assert!((hit.pose[0] - pose[0]).abs() < 1e-9);
    // Each of the other across-field lines gives its own interval, in both directions.
    assert!(m.matches.len() >= 4, "{}", m.matches.len());
}

/// The segment noise propagated through the two-point line matches Monte Carlo.
#[test]
fn segment_noise_matches_sampling() {
    use rand::SeedableRng;
    let h = crate::humanoid::CAMERA_HEIGHT_M;
    let seg = SegmentPercept { a: [1.2, -0.8], b: [2.0, 0.9] };
    let (vb, vd, vp) = (0.02f64.powi(2), 0.015f64.powi(2), 0.01f64.powi(2));
    let r = segment_noise(&seg, vb, vd, vp);
    let mut rng = crate::random::SimRng::seed_from_u64(5);
    let mut n = || -> f64 { crate::random::normal(&mut rng) };
    let z0 = seg.line();
    let (mut s_rr, mut s_aa, mut s_ra) = (0.0, 0.0, 0.0);
    let count = 4000;
    for _ in 0..count {
        let pitch = vp.sqrt() * n();
        let mut end = |p: [f64; 2]| {
            let d = libm::hypot(p[0], p[1]);
            let b = libm::atan2(p[1], p[0]) + vb.sqrt() * n();
            let dep = libm::atan2(h, d) + vd.sqrt() * n() + pitch;
            let dd = h / libm::tan(dep);
            [dd * libm::cos(b), dd * libm::sin(b)]
        };
        let z = SegmentPercept { a: end(seg.a), b: end(seg.b) }.line();
        let (er, ea) = (z.rho - z0.rho, wrap_angle(z.alpha - z0.alpha));
        s_rr += er * er;
        s_aa += ea * ea;
        s_ra += er * ea;
    }
    let c = count as f64;
    let (mrr, maa, mra) = (s_rr / c, s_aa / c, s_ra / c);
    assert!((mrr / r[(0, 0)] - 1.0).abs() < 0.15, "{mrr} vs {}", r[(0, 0)]);
    assert!((maa / r[(1, 1)] - 1.0).abs() < 0.15, "{maa} vs {}", r[(1, 1)]);
    assert!((mra - r[(0, 1)]).abs() < 0.15 * (r[(0, 0)] * r[(1, 1)]).sqrt(), "{mra} vs {}", r[(0, 1)]);
}
