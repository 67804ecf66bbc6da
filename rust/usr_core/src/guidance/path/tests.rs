//! Tests of the path kinds, the nearest point and the curvature queries.

use super::*;
use proptest::prelude::*;

fn params(kind: PathKind) -> PathParams {
    PathParams {
        kind,
        ..PathParams::default()
    }
}

#[test]
fn wrap_angle_range() {
    assert_eq!(wrap_angle(PI), PI);
    assert_eq!(wrap_angle(-PI), PI);
    assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    assert!((wrap_angle(-7.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-9);
    assert_eq!(wrap_angle(0.0), 0.0);
}

proptest! {
    #[test]
    fn wrap_angle_in_range_and_equivalent(a in -100.0f64..100.0) {
        let w = wrap_angle(a);
        prop_assert!(w > -PI && w <= PI);
        prop_assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-9);
    }
}

#[test]
fn line_matches_analytic() {
    let mut p = params(PathKind::Line);
    p.start = [1.0, -2.0];
    p.heading = 0.7;
    p.length = 13.0;
    let path = Path::new(&p).unwrap();
    assert_eq!(path.length(), 13.0);
    assert!(!path.is_closed());
    for s in [0.0, 0.013, 5.5, 12.99, 13.0] {
        let q = path.at(s);
        assert!((q.x - (1.0 + s * 0.7f64.cos())).abs() < 1e-12);
        assert!((q.y - (-2.0 + s * 0.7f64.sin())).abs() < 1e-12);
        assert!((q.gamma - 0.7).abs() < 1e-12 && q.kappa == 0.0);
    }
    // clamping
    assert_eq!(path.at(-3.0).s, 0.0);
    assert_eq!(path.at(99.0).s, 13.0);
}

#[test]
fn circle_matches_analytic_and_wraps() {
    for r in [5.0, -3.0] {
        let mut p = params(PathKind::Circle);
        p.radius = r;
        p.heading = 0.3;
        p.start = [2.0, 1.0];
        let path = Path::new(&p).unwrap();
        assert!(path.is_closed());
        assert!((path.length() - TAU * r.abs()).abs() < 1e-12);
        let (cx, cy) = (2.0 - r * 0.3f64.sin(), 1.0 + r * 0.3f64.cos());
        for i in 0..200 {
            let s = path.length() * f64::from(i) / 200.0;
            let q = path.at(s);
            // chord sagitta between samples bounds the interpolation error: ds^2/(8R)
            let rr = (q.x - cx).hypot(q.y - cy);
            assert!((rr - r.abs()).abs() < 2e-5, "radius {rr}");
            assert!((q.kappa - 1.0 / r).abs() < 1e-12);
            assert!(wrap_angle(q.gamma - (0.3 + s / r)).abs() < 1e-9);
        }
        let a = path.at(1.0);
        let b = path.at(1.0 + 3.0 * path.length());
        assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
        let c = path.at(-1.0);
        let d = path.at(path.length() - 1.0);
        assert!((c.x - d.x).abs() < 1e-9 && (c.s - d.s).abs() < 1e-9);
    }
}

#[test]
fn circle_turns_left_for_positive_radius() {
    let path = Path::new(&params(PathKind::Circle)).unwrap();
    let q = path.at(1.0);
    assert!(q.y > 0.0, "ccw from heading 0 goes to +y");
    assert!(q.gamma > 0.0 && q.kappa > 0.0);
}

#[test]
fn sinusoid_matches_analytic() {
    let mut p = params(PathKind::Sinusoid);
    p.length = 40.0;
    let path = Path::new(&p).unwrap();
    let k = TAU / p.wavelength;
    let (xs, ys) = path.samples();
    for i in (0..xs.len()).step_by(37) {
        // on the curve y = A sin(k x)
        assert!((ys[i] - p.amplitude * (k * xs[i]).sin()).abs() < 1e-9);
        let q = path.at(i as f64 * path.spacing());
        let d1 = p.amplitude * k * (k * q.x).cos();
        let d2 = -p.amplitude * k * k * (k * q.x).sin();
        assert!((q.gamma - d1.atan()).abs() < 1e-9);
        assert!((q.kappa - d2 / (1.0 + d1 * d1).powf(1.5)).abs() < 1e-9);
    }
    // arc length: the table spans 40 m of curve; check with a fine independent quadrature
    let xe = *xs.last().unwrap();
    let m = 200_000;
    let h = xe / f64::from(m);
    let arc: f64 = (0..m)
        .map(|j| {
            let x = (f64::from(j) + 0.5) * h;
            (1.0 + (p.amplitude * k * (k * x).cos()).powi(2)).sqrt() * h
        })
        .sum();
    assert!((arc - 40.0).abs() < 1e-6, "arc {arc}");
}

#[test]
fn spacing_is_arc_length() {
    for kind in [
        PathKind::Line,
        PathKind::Sinusoid,
        PathKind::Circle,
        PathKind::Waypoints,
        PathKind::Random,
    ] {
        let mut p = params(kind);
        p.length = 30.0;
        p.resolution = 0.05;
        let path = Path::new(&p).unwrap();
        let ds = path.spacing();
        assert!(ds <= 0.05 && ds > 0.049, "{kind:?} ds {ds}");
        let n = ((path.length() / 0.05).ceil()) as usize;
        let (xs, ys) = path.samples();
        assert_eq!(xs.len(), n + 1);
        for i in 0..n {
            let chord = (xs[i + 1] - xs[i]).hypot(ys[i + 1] - ys[i]);
            // chord = arc (1 - kappa^2 ds^2 / 24 + ...)
            assert!(
                (chord - ds).abs() < 1e-4 * ds,
                "{kind:?} i {i} chord {chord}"
            );
        }
    }
}

#[test]
fn nearest_local_equals_global_near_path() {
    for kind in [
        PathKind::Sinusoid,
        PathKind::Circle,
        PathKind::Waypoints,
        PathKind::Random,
    ] {
        let mut p = params(kind);
        p.length = 30.0;
        let path = Path::new(&p).unwrap();
        for i in 1..60 {
            let s = path.length() * f64::from(i) / 60.0;
            let q = path.at(s);
            for off in [-0.3, 0.1, 0.4] {
                let (px, py) = (q.x - off * q.gamma.sin(), q.y + off * q.gamma.cos());
                let g = path.nearest_global(px, py);
                for guess in [s - 0.5, s + 0.7] {
                    let l = path.nearest(px, py, guess);
                    let dl = (l.x - px).hypot(l.y - py);
                    let dg = (g.x - px).hypot(g.y - py);
                    assert!((dl - dg).abs() < 1e-9, "{kind:?} s {s} off {off}");
                    assert!((dl - off.abs()).abs() < 1e-3, "{kind:?} {dl} {off}");
                    assert!((cross_track(px, py, &l) - off).abs() < 1e-3);
                }
            }
        }
    }
}

#[test]
fn nearest_stays_on_circle_branch_near_centre() {
    let path = Path::new(&params(PathKind::Circle)).unwrap(); // centre (0, 5), R 5
    let near = path.at(0.0); // (0, 0), the bottom of the circle
                             // a point just past the centre, on the far side: globally nearest is the top
    let (px, py) = (0.0, 5.2);
    let g = path.nearest_global(px, py);
    assert!(g.y > 9.0);
    let l = path.nearest(px, py, near.s);
    // it moved at most one search window (2 m) from its start, not to the top (15.7 m)
    let moved = wrap_angle((l.s - near.s) / 5.0).abs() * 5.0;
    assert!(moved <= 2.0 + 0.05, "moved {moved}");
    assert!(l.y < 1.0, "jumped to the far side: {l:?}");
}

#[test]
fn nearest_stays_on_sinusoid_lobe() {
    let mut p = params(PathKind::Sinusoid);
    p.amplitude = 2.0;
    p.wavelength = 8.0;
    p.length = 40.0;
    let path = Path::new(&p).unwrap();
    // a peak at x = 2 (y = 2); a point below it, between two flanks
    let s_peak = path.nearest_global(2.0, 2.0).s;
    let (px, py) = (2.0, -1.0);
    let l = path.nearest(px, py, s_peak);
    assert!((l.s - s_peak).abs() <= 2.05, "{} vs {s_peak}", l.s);
    // a point near the first flank, warm-started on that flank, stays on it
    let q = path.at(1.0);
    let l2 = path.nearest(q.x + 0.05, q.y - 0.05, 1.0);
    assert!((l2.s - 1.0).abs() < 0.2);
}

#[test]
fn nearest_clamps_at_open_ends() {
    let path = Path::new(&params(PathKind::Line)).unwrap();
    let l = path.nearest(-0.5, 0.3, 0.0);
    assert_eq!(l.s, 0.0);
    assert!((cross_track(-0.5, 0.3, &l) - 0.3).abs() < 1e-12);
    let e = path.nearest(150.0, -1.0, 99.0);
    assert_eq!(e.s, 100.0);
    // a non-finite query point does not panic and keeps the particle on the table
    let q = path.nearest(f64::NAN, 0.0, 3.0);
    assert!(q.s.is_finite() && q.x.is_finite());
    assert!(path.at(f64::NAN).s == 0.0 && path.at(f64::INFINITY).s == 100.0);
}

#[test]
fn cross_track_sign_convention() {
    let p = PathPoint {
        s: 0.0,
        x: 1.0,
        y: 1.0,
        gamma: 0.0,
        kappa: 0.0,
    };
    assert!(
        (cross_track(3.0, 1.5, &p) - 0.5).abs() < 1e-12,
        "left of +x is +"
    );
    assert!((cross_track(3.0, 0.5, &p) + 0.5).abs() < 1e-12);
    let up = PathPoint {
        gamma: PI / 2.0,
        ..p
    };
    assert!(
        (cross_track(0.0, 1.0, &up) - 1.0).abs() < 1e-12,
        "left of +y is -x"
    );
}

#[test]
fn rounded_polyline_is_smooth_and_arcs_have_corner_curvature() {
    let p = params(PathKind::Waypoints);
    let path = Path::new(&p).unwrap();
    let n = path.intervals();
    let ds = path.spacing();
    for i in 0..n {
        let dg = (path.gamma[i + 1] - path.gamma[i]).abs();
        assert!(dg <= ds / p.corner_radius + 1e-9, "gamma jump {dg} at {i}");
    }
    let k = &path.kappa;
    assert!(k.iter().all(|&v| v == 0.0 || (v.abs() - 0.5).abs() < 1e-12));
    // four turns of 45 degrees: arc length with curvature = 4 * R * pi / 4
    let arc = k.iter().filter(|v| **v != 0.0).count() as f64 * ds;
    assert!((arc - 2.0 * PI).abs() < 5.0 * ds, "arc {arc}");
    // total: straights + arcs
    let t = 2.0 * (PI / 8.0).tan();
    let total = 6.0 + 32f64.sqrt() * 2.0 + 6.0 + 10.0 - 8.0 * t + 2.0 * PI;
    assert!((path.length() - total).abs() < 1e-9);
    // ends at the last waypoint, passing the arcs tangentially
    let end = path.at(path.length());
    assert!((end.x - 30.0).abs() < 1e-9 && end.y.abs() < 1e-9 && end.gamma.abs() < 1e-9);
    let mid = path.nearest_global(13.0, 4.0);
    assert!((mid.y - 4.0).abs() < 1e-9 && mid.gamma.abs() < 1e-9);
    assert!(path.curvature_ahead(0.0, 3.0) < 1e-12);
    assert!((path.curvature_ahead(0.0, 6.0) - 0.5).abs() < 1e-12);
}

#[test]
fn corner_that_does_not_fit_is_rejected() {
    let mut p = params(PathKind::Waypoints);
    p.corner_radius = 20.0;
    let e = Path::new(&p).unwrap_err().to_string();
    assert!(e.starts_with("path.corner_radius:"), "{e}");
    p.corner_radius = 2.0;
    p.waypoints = vec![[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]];
    let e = p.validate("path").unwrap_err().to_string();
    assert!(e.starts_with("path.waypoints:"), "{e}");
    p.waypoints = vec![[0.0, 0.0]];
    assert!(p
        .validate("path")
        .unwrap_err()
        .to_string()
        .starts_with("path.waypoints:"));
    p.waypoints = vec![[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]];
    assert!(p.validate("path").is_err());
    // collinear interior point: no arc, still valid
    p.waypoints = vec![[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]];
    let path = Path::new(&p).unwrap();
    assert!((path.length() - 3.0).abs() < 1e-12);
}

#[test]
fn validation_names_fields() {
    type Case = (&'static str, Box<dyn Fn(&mut PathParams)>);
    let cases: Vec<Case> = vec![
        ("cfg.resolution", Box::new(|p| p.resolution = 0.0001)),
        ("cfg.resolution", Box::new(|p| p.resolution = 0.9)),
        ("cfg.radius", Box::new(|p| p.radius = 0.0)),
        ("cfg.length", Box::new(|p| p.length = -1.0)),
        ("cfg.wavelength", Box::new(|p| p.wavelength = 0.0)),
        ("cfg.corner_radius", Box::new(|p| p.corner_radius = 0.0)),
        (
            "cfg.curvature_max",
            Box::new(|p| p.curvature_max = f64::NAN),
        ),
        ("cfg.curvature_scale", Box::new(|p| p.curvature_scale = 0.0)),
        ("cfg.heading", Box::new(|p| p.heading = 100.0)),
        ("cfg.start[1]", Box::new(|p| p.start[1] = f64::INFINITY)),
        ("cfg.search_window", Box::new(|p| p.search_window = 0.0)),
        (
            "cfg.resolution",
            Box::new(|p| {
                p.kind = PathKind::Line;
                p.length = 1e5;
                p.resolution = 0.001;
            }),
        ),
    ];
    assert!(PathParams::default().validate("cfg").is_ok());
    for (field, set) in cases {
        let mut p = PathParams::default();
        set(&mut p);
        let e = p.validate("cfg").unwrap_err().to_string();
        assert!(e.starts_with(&format!("{field}:")), "{field}: {e}");
    }
}

#[test]
fn random_path_reproducible_and_bounded() {
    let mut p = params(PathKind::Random);
    p.seed = 7;
    p.length = 60.0;
    let a = Path::new(&p).unwrap();
    let b = Path::new(&p).unwrap();
    assert_eq!(a.samples(), b.samples());
    p.seed = 8;
    let c = Path::new(&p).unwrap();
    assert_ne!(a.samples().0, c.samples().0);
    for path in [&a, &c] {
        let km = path.kappa.iter().fold(0.0_f64, |m, k| m.max(k.abs()));
        assert!((km - 0.15).abs() < 1e-12, "max curvature {km}");
        assert!((path.curvature_ahead(0.0, 1e9) - km).abs() < 1e-15);
        // kappa is the derivative of gamma along the table
        for i in 0..path.intervals() {
            let dg = (path.gamma[i + 1] - path.gamma[i]) / path.spacing();
            let km = 0.5 * (path.kappa[i] + path.kappa[i + 1]);
            assert!((dg - km).abs() < 1e-4);
        }
    }
    assert_eq!(a.at(0.0).x, 0.0);
}

#[test]
fn curvature_ahead_matches_scan() {
    let mut p = params(PathKind::Random);
    p.length = 50.0;
    p.seed = 3;
    let path = Path::new(&p).unwrap();
    let mut circ = params(PathKind::Circle);
    circ.radius = -2.0;
    let cpath = Path::new(&circ).unwrap();
    assert!((cpath.curvature_ahead(12.0, 5.0) - 0.5).abs() < 1e-12);
    for (s, h) in [
        (0.0, 0.3),
        (3.3, 7.1),
        (10.0, 0.0),
        (45.0, 20.0),
        (1.0, 40.0),
    ] {
        let got = path.curvature_ahead(s, h);
        let mut want = 0.0_f64;
        let m = 20_000;
        for j in 0..=m {
            let u = (s + h * f64::from(j) / f64::from(m)).min(path.length());
            want = want.max(path.at(u).kappa.abs());
        }
        assert!(
            got >= want - 1e-12 && got <= want + 1e-6,
            "s {s} h {h}: {got} vs {want}"
        );
    }
}

proptest! {
    /// The kept query equals the plain one, bit for bit, along a walk of windows that creep
    /// (within a sample spacing), jump, wrap on a closed path and change their horizon, with
    /// one `AheadKept` throughout.
    #[test]
    fn curvature_ahead_kept_is_curvature_ahead(
        seed in 0u64..50,
        closed in any::<bool>(),
        s0 in -5.0f64..60.0,
        moves in proptest::collection::vec((-0.02f64..0.05, 0.0f64..1.0, 0.0f64..12.0), 1..60),
    ) {
        let path = if closed {
            let mut c = params(PathKind::Circle);
            c.radius = 3.0;
            Path::new(&c).unwrap()
        } else {
            let mut p = params(PathKind::Random);
            p.length = 50.0;
            p.seed = seed;
            Path::new(&p).unwrap()
        };
        let mut kept = AheadKept::default();
        let mut s = s0;
        for (ds, jump, h) in moves {
            s += if jump < 0.1 { 40.0 * jump - 2.0 } else { ds };
            let h = if jump > 0.8 { 30.0 } else { h };
            prop_assert_eq!(
                path.curvature_ahead_kept(s, h, &mut kept).to_bits(),
                path.curvature_ahead(s, h).to_bits(),
                "s {} h {}", s, h
            );
        }
    }
}

#[test]
fn path_is_send_sync() {
    fn is<T: Send + Sync>() {}
    is::<Path>();
}
