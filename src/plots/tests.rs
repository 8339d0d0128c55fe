use super::*;

/// A unique, empty temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!(
            "flexloop-plots-{tag}-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// `n` samples 1 ms apart: the paper's helix for the first half, its end
/// point after; a stage switch halfway; sine-wave errors and vibrations.
fn synthetic(n: usize) -> Vec<PeriodRecord> {
    let half = n / 2;
    (0..n)
        .map(|k| {
            let t = k as f64 * 1e-3;
            let u = (k.min(half) as f64 / half as f64).min(1.0);
            let th = 3.0
                * std::f64::consts::PI
                * (u - (2.0 * std::f64::consts::PI * u).sin() / (2.0 * std::f64::consts::PI));
            let tip_des = [
                0.68315 + 0.25 * th.cos(),
                0.25 * th.sin(),
                0.04453 + 0.025 * th / std::f64::consts::TAU,
            ];
            let w = 2.0 * std::f64::consts::PI * 5.0;
            let decay = (-2.0 * t).exp();
            let e = 0.01 * decay * (w * t).sin();
            PeriodRecord {
                t,
                q: [th * 0.3 + e, 1.0 + e * 2.0, -2.0 + e * 3.0],
                qd: [0.3, 0.0, e * w],
                q_des: [th * 0.3, 1.0, -2.0],
                qd_des: [0.3, 0.0, 0.0],
                tip: [tip_des[0] + e, tip_des[1] - e, tip_des[2] + 0.5 * e],
                tip_vel: [e * w, 0.0, 0.0],
                tip_des,
                tip_vel_des: [0.0; 3],
                torque: [10.0 * (w * t).sin(), 40.0 + 5.0 * (w * t).cos(), 3.0],
                stage: if k < half { 1 } else { 2 },
                link2_tip_v: 1e-4 * decay * (w * t).sin(),
                link2_tip_v_rate: 1e-4 * w * decay * (w * t).cos(),
                link3_tip_slope: 2e-3 * decay * (3.0 * w * t).sin(),
                link3_tip_slope_rate: 0.5 * decay * (3.0 * w * t).cos(),
                ..PeriodRecord::default()
            }
        })
        .collect()
}

fn check_files(paths: &[PathBuf], dir: &Path) {
    assert_eq!(paths.len(), 2 * FIGURE_NAMES.len());
    for stem in FIGURE_NAMES {
        for ext in ["png", "svg"] {
            let path = dir.join(format!("{stem}.{ext}"));
            assert!(paths.contains(&path), "{} not returned", path.display());
            let bytes = fs::read(&path).unwrap();
            assert!(
                bytes.len() > 10_000,
                "{} is only {} bytes",
                path.display(),
                bytes.len()
            );
            if ext == "png" {
                assert!(
                    bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
                    "{} is not a PNG",
                    path.display()
                );
            } else {
                let text = String::from_utf8(bytes).unwrap();
                assert!(text.contains("<svg"), "{} is not an SVG", path.display());
                assert!(
                    text.contains("Joint") || text.contains("Desired") || text.contains("Flexible")
                );
            }
        }
    }
}

#[test]
fn writes_every_figure_as_png_and_svg() {
    let tmp = TempDir::new("all");
    let dir = tmp.0.join("nested/out");
    let paths = tracking_figures(&synthetic(600), "synthetic case", &dir).unwrap();
    check_files(&paths, &dir);
}

/// `FLEXLOOP_PLOT_DIR=/some/dir cargo test -p flexloop --lib -- --ignored
/// plots::tests::figures_for_inspection` keeps the figures of the
/// synthetic, the odd and the one-sample data there, in subdirectories.
#[test]
#[ignore = "writes into FLEXLOOP_PLOT_DIR for a person to look at"]
fn figures_for_inspection() {
    let dir = PathBuf::from(std::env::var_os("FLEXLOOP_PLOT_DIR").expect("set FLEXLOOP_PLOT_DIR"));
    tracking_figures(&synthetic(3000), "synthetic case", &dir.join("synthetic")).unwrap();
    tracking_figures(&odd_samples(), LONG_TITLE, &dir.join("odd")).unwrap();
    tracking_figures(&synthetic(1), "one sample", &dir.join("one")).unwrap();
}

#[test]
fn empty_input_is_an_error() {
    let tmp = TempDir::new("empty");
    let err = tracking_figures(&[], "empty", &tmp.0).unwrap_err();
    assert!(err.to_string().contains("no samples"), "{err}");
    assert!(!tmp.0.exists(), "nothing should be written");
}

#[test]
fn odd_data_does_not_panic() {
    let samples = odd_samples();
    let tmp = TempDir::new("odd");
    let paths = tracking_figures(&samples, LONG_TITLE, &tmp.0).unwrap();
    check_files(&paths, &tmp.0);
    // A single sample, too.
    let tmp1 = TempDir::new("one");
    let paths = tracking_figures(&samples[..1], "one sample", &tmp1.0).unwrap();
    assert_eq!(paths.len(), 8);
}

const LONG_TITLE: &str = "odd data: NaN, ±inf, constant, tiny and huge values, all in \
    stage 2, under a title far too long for one line at the figure title's usual size";

/// Synthetic samples spoilt with NaN, infinite, constant, tiny and huge
/// values, all in stage 2.
fn odd_samples() -> Vec<PeriodRecord> {
    let mut samples = synthetic(300);
    for (k, s) in samples.iter_mut().enumerate() {
        // NaN and infinite stretches, constant and huge series.
        if k % 37 == 0 {
            s.q[0] = f64::NAN;
            s.tip[1] = f64::INFINITY;
            s.link2_tip_v = f64::NEG_INFINITY;
        }
        s.torque = [5.0, 0.0, 1e-250];
        s.link3_tip_slope = 1e200;
        s.link3_tip_slope_rate = f64::NAN;
        s.stage = 2;
    }
    samples[10].t = f64::NAN;
    samples
}

#[test]
fn unwritable_directory_is_an_error_naming_it() {
    let tmp = TempDir::new("blocked");
    fs::create_dir_all(&tmp.0).unwrap();
    let file = tmp.0.join("not-a-dir");
    fs::write(&file, b"x").unwrap();
    let err = tracking_figures(&synthetic(50), "blocked", &file.join("sub")).unwrap_err();
    assert!(format!("{err:#}").contains("not-a-dir"), "{err:#}");
}

#[test]
fn decimation_keeps_the_extremes_and_ends() {
    let pts: Vec<(f64, f64)> = (0..20_000)
        .map(|k| {
            let t = k as f64 * 1e-3;
            (t, (37.0 * t).sin() + if k == 12_345 { 5.0 } else { 0.0 })
        })
        .collect();
    let out = decimate(&pts, (0.0, 20.0), 1000);
    assert!(out.len() <= 4000, "{}", out.len());
    assert_eq!(out.first(), pts.first());
    assert_eq!(out.last(), pts.last());
    assert!(out.contains(&pts[12_345]));
    assert!(out.windows(2).all(|w| w[0].0 < w[1].0));
    // Short series are left alone.
    assert_eq!(decimate(&pts[..100], (0.0, 0.1), 1000), pts[..100].to_vec());
}

#[test]
fn ranges_are_sensible() {
    assert_eq!(data_range([].into_iter(), 0.1), (-1.0, 1.0));
    assert_eq!(
        data_range([f64::NAN, f64::INFINITY].into_iter(), 0.1),
        (-1.0, 1.0)
    );
    assert_eq!(data_range([0.0, 0.0].into_iter(), 0.1), (-1.0, 1.0));
    let (lo, hi) = data_range([2.0, 2.0].into_iter(), 0.1);
    assert!(lo < 2.0 && hi > 2.0);
    assert_eq!(
        data_range([0.0, 1.0, f64::NAN].into_iter(), 0.0),
        (0.0, 1.0)
    );
    let f = AxisFormat::new(-2e-4, 2e-4);
    assert_eq!(f.exp, -4);
    assert_eq!(f.format(1e-4), "1.0");
    assert_eq!(f.describe("v (m)"), "v (10⁻⁴ m)");
    assert_eq!(f.describe("v"), "v (×10⁻⁴)");
    assert_eq!(AxisFormat::new(0.0, 2e5).describe("τ (N m)"), "τ (10⁵ N m)");
    assert_eq!(AxisFormat::new(0.0, 3.0).format(-0.0001), "0.0");
}

/// Three histograms of a few thousand synthetic latencies each (a base,
/// an exponential body and rare spikes), as `.hgrm` text.
fn synthetic_hgrms() -> Vec<(String, String)> {
    // (name, base µs, body mean µs, spike every n samples, spike µs)
    let specs = [
        ("plant_wakeup", 4.0, 3.0, 400, 180.0),
        ("round_trip", 22.0, 9.0, 250, 650.0),
        ("control_law", 1.5, 0.4, 900, 35.0),
    ];
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    specs
        .iter()
        .enumerate()
        .map(|(i, &(name, base, mean, every, spike))| {
            let mut h = flexloop_rt::LatencyHistogram::new(name);
            for k in 0..3000 + 1000 * i {
                let mut us = base - mean * (1.0 - uniform()).ln();
                if k % every == every / 2 {
                    us += spike * (0.5 + uniform());
                }
                h.record((us * 1e3) as u64);
            }
            (name.to_string(), h.to_hgrm())
        })
        .collect()
}

fn synthetic_curves() -> Vec<(String, Vec<(f64, f64)>)> {
    synthetic_hgrms()
        .into_iter()
        .map(|(name, text)| (name, hgrm_points(&text)))
        .collect()
}

fn check_latency_files(paths: &[PathBuf], dir: &Path, names: &[&str]) {
    let expected: Vec<PathBuf> = ["png", "svg"]
        .iter()
        .map(|ext| dir.join(format!("{LATENCY_FIGURE_NAME}.{ext}")))
        .collect();
    assert_eq!(paths, expected.as_slice());
    let png = fs::read(&paths[0]).unwrap();
    assert!(png.len() > 10_000, "the PNG is only {} bytes", png.len());
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    let svg = fs::read_to_string(&paths[1]).unwrap();
    assert!(svg.len() > 10_000, "the SVG is only {} bytes", svg.len());
    assert!(svg.contains("<svg"), "not an SVG");
    for label in ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%"] {
        assert!(
            svg.lines().any(|l| l.trim() == label),
            "no tick label {label}"
        );
    }
    for name in names {
        assert!(svg.contains(name), "no legend entry {name}");
    }
}

#[test]
fn latency_figure_writes_png_and_svg() {
    let curves = synthetic_curves();
    let tmp = TempDir::new("latency");
    let dir = tmp.0.join("nested/out");
    let paths = latency_figure(&curves, "synthetic histograms", &dir).unwrap();
    check_latency_files(&paths, &dir, &["plant_wakeup", "round_trip", "control_law"]);
    // Their values span more than two decades: a log latency axis.
    let chart = LatencyChart::new(&curves, "t");
    assert!(chart.y.log);
    assert_eq!(chart.x_decades, 5);
    assert!(chart.lines.iter().all(|l| !l.points.is_empty()));
}

#[test]
fn latency_figure_odd_curves() {
    // A narrow range (linear axis), a curve with nothing usable, a
    // single point, NaN, ±inf and percentiles at or above 1, a curve
    // reaching 99.99999 %.
    let curves = vec![
        (
            "narrow".to_string(),
            vec![(0.0, 20.0), (0.5, 21.0), (0.9, 25.0), (0.999, 40.0)],
        ),
        ("unusable".to_string(), vec![(1.0, 5.0), (0.5, f64::NAN)]),
        ("one point".to_string(), vec![(0.99, 30.0)]),
        ("zero".to_string(), vec![(0.0, 0.0), (0.5, 0.0)]),
        (
            "spoilt".to_string(),
            vec![
                (0.0, 22.0),
                (f64::NAN, 23.0),
                (0.9, f64::INFINITY),
                (0.99, 28.0),
                (0.999_999_9, 55.0),
                (1.0, 60.0),
                (1.5, 70.0),
            ],
        ),
    ];
    let chart = LatencyChart::new(&curves, "odd");
    assert!(!chart.y.log, "20..55 µs is under two decades");
    assert_eq!(chart.x_decades, 7);
    assert_eq!(chart.lines[1].label, "unusable (no data)");
    assert_eq!(chart.lines[4].points.len(), 3);
    let tmp = TempDir::new("latency-odd");
    let paths = latency_figure(&curves, LONG_TITLE, &tmp.0).unwrap();
    check_latency_files(&paths, &tmp.0, &["narrow", "unusable", "one point"]);
}

#[test]
fn latency_figure_without_data_is_an_error() {
    let tmp = TempDir::new("latency-empty");
    let err = latency_figure(&[], "empty", &tmp.0).unwrap_err();
    assert!(err.to_string().contains("no latency curves"), "{err}");
    let useless = vec![
        ("none".to_string(), vec![]),
        (
            "at 100 %".to_string(),
            vec![(1.0, 3.0), (0.5, f64::NAN), (0.9, f64::NEG_INFINITY)],
        ),
    ];
    let err = latency_figure(&useless, "useless", &tmp.0).unwrap_err();
    assert!(err.to_string().contains("no latency points"), "{err}");
    assert!(!tmp.0.exists(), "nothing should be written");
}

#[test]
fn hgrm_points_reads_the_rows() {
    for (name, text) in synthetic_hgrms() {
        let points = hgrm_points(&text);
        // One point per row: the lines between the header and the footer.
        let rows = text
            .lines()
            .skip(1)
            .take_while(|l| !l.starts_with('#'))
            .filter(|l| !l.trim().is_empty())
            .count();
        assert_eq!(points.len(), rows, "{name}");
        assert!(points.len() > 50, "{name}: {}", points.len());
        assert!(
            points
                .windows(2)
                .all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1),
            "{name}: percentiles and values ascend"
        );
        let (first, last) = (points[0], points[points.len() - 1]);
        assert!(first.0 < 0.01 && first.1 > 0.0, "{name}: {first:?}");
        assert_eq!(last.0, 1.0, "{name}: the 100 % row");
        assert!(points[..points.len() - 1].iter().all(|p| p.0 < 1.0));
        // The values are those of the rows' first column.
        let max: f64 = text
            .lines()
            .find_map(|l| l.strip_prefix("#[Max     ="))
            .and_then(|l| l.split(',').next())
            .map(|v| v.trim().parse().unwrap())
            .unwrap();
        assert!(
            (last.1 - max).abs() <= 1e-3 * max,
            "{name}: {last:?} vs {max}"
        );
        // Junk, blank and comment lines before the table, and anything
        // after its footer, change nothing.
        let noisy = format!(
            "# a comment\nnot a row\n1.0 x 3\n\n{text}\n  Value Percentile\n1.0 0.5 3 2.0\n"
        );
        assert_eq!(hgrm_points(&noisy), points, "{name}");
    }
    assert!(hgrm_points("").is_empty());
    assert_eq!(
        hgrm_points("1.5 0.25 3 1.33\n2 NaN 4\ninf 0.5 5\n3 1.5 6\n4 0.75 7 4.00\n"),
        vec![(0.25, 1.5), (0.75, 4.0)]
    );
}

#[test]
fn latency_axis_ticks_and_labels() {
    assert_eq!(
        (0..=6).map(percentile_label).collect::<Vec<_>>(),
        ["0%", "90%", "99%", "99.9%", "99.99%", "99.999%", "99.9999%"]
    );
    assert_eq!(log_label(0.0), "1");
    assert_eq!(log_label(2f64.log10() - 2.0), "0.02");
    assert_eq!(log_label(5f64.log10() + 2.0), "500");
    assert_eq!(log_label(4.0), "10000");
    assert_eq!(log_label(7.0), "10⁷");
    assert_eq!(log_label(2f64.log10() - 5.0), "2·10⁻⁵");
    let log = LatencyAxis::new(1.5, 900.0);
    assert!(log.log);
    assert_eq!(log.range, (0.0, 3.0));
    assert_eq!(log.bold.len(), 3 * 3 + 1);
    let lin = LatencyAxis::new(20.0, 55.0);
    assert!(!lin.log);
    assert_eq!(lin.range.0, 0.0);
    assert!(
        lin.bold.len() >= 5 && lin.bold.len() <= 12,
        "{:?}",
        lin.bold
    );
    assert_eq!(lin.label(lin.bold[1]), "10");
    let zero = LatencyAxis::new(0.0, 0.0);
    assert!(zero.range.0 < 0.0 && zero.range.1 > 0.0, "{:?}", zero.range);
    let negative = LatencyAxis::new(-5.0, -1.0);
    assert!(!negative.log && negative.range.0 < -5.0 && negative.range.1 > -1.0);
    let tight = LatencyAxis::new(1000.0, 1010.0);
    assert!(tight.range.0 > 990.0 && tight.range.1 < 1020.0);
    assert_eq!(tight.format.decimals, 0, "{:?}", tight.bold);
    assert_eq!(tight.label(1002.0), "1002");
    let quarters = LatencyAxis::new(0.5, 1.8);
    assert!(quarters.bold.contains(&0.25), "{:?}", quarters.bold);
    assert_eq!(quarters.label(0.25), "0.25");
    assert_eq!(quarters.label(1.0), "1.00");
}

#[test]
fn legend_goes_where_the_lines_are_not() {
    let dim = (1000, 600);
    let size = (200, 100);
    // Nothing, or a line along the bottom: top left.
    assert_eq!(quietest_corner(dim, size, &[]), (16, 14));
    assert_eq!(
        quietest_corner(dim, size, &[vec![(0, 590), (1000, 590)]]),
        (16, 14)
    );
    // A line from the top left down to the bottom right, then a line
    // across the top: the other corners in turn.
    let diagonal = vec![(0, 0), (1000, 600)];
    assert_eq!(
        quietest_corner(dim, size, std::slice::from_ref(&diagonal)),
        (784, 14)
    );
    let top = vec![(0, 20), (1000, 20)];
    assert_eq!(quietest_corner(dim, size, &[diagonal, top]), (16, 486));
}

/// `FLEXLOOP_PLOT_DIR=/some/dir cargo test -p flexloop --lib -- --ignored
/// plots::tests::latency_figures_for_inspection` keeps the latency
/// figures of the synthetic and the odd curves there.
#[test]
#[ignore = "writes into FLEXLOOP_PLOT_DIR for a person to look at"]
fn latency_figures_for_inspection() {
    let dir = PathBuf::from(std::env::var_os("FLEXLOOP_PLOT_DIR").expect("set FLEXLOOP_PLOT_DIR"));
    latency_figure(
        &synthetic_curves(),
        "synthetic histograms",
        &dir.join("latency"),
    )
    .unwrap();
    let narrow = vec![
        (
            "narrow".to_string(),
            vec![(0.0, 20.0), (0.5, 21.0), (0.9, 25.0), (0.999, 40.0)],
        ),
        ("unusable".to_string(), vec![(1.0, 5.0)]),
        ("one point".to_string(), vec![(0.99, 30.0)]),
        (
            "deep tail".to_string(),
            vec![(0.0, 22.0), (0.99, 28.0), (0.999_999_9, 55.0)],
        ),
    ];
    latency_figure(&narrow, LONG_TITLE, &dir.join("latency_odd")).unwrap();
    // Six curves with the process's histogram names, over eight decades.
    let names = [
        "plant_wakeup",
        "round_trip",
        "plant_integration",
        "controller_state_latency",
        "control_law",
        "controller_total",
    ];
    let base = synthetic_curves();
    let six: Vec<(String, Vec<(f64, f64)>)> = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let scale = 10f64.powi(i as i32 - 2);
            let points = base[i % 3].1.iter().map(|&(p, v)| (p, v * scale)).collect();
            (name.to_string(), points)
        })
        .collect();
    latency_figure(&six, "six histograms", &dir.join("latency_six")).unwrap();
}
