//! The paper's Table 2 reproduced: the shape the issue asks for, from the
//! three built-in cases run offline (3 s each at 1 kHz, NE = 2), and on a
//! plant of NE = 8 under the same NE = 2 model.

use flexloop::results::{PeakFinal, TrackingErrors};
use flexloop::sim::Scalar;
use flexloop::table2::{PAPER, run, run_as, run_on};

/// Table 2's four rows of two runs, side by side.
fn rows<'a>(a: &'a TrackingErrors, b: &'a TrackingErrors) -> [(&'a PeakFinal, &'a PeakFinal); 4] {
    [
        (&a.joint_pos_deg, &b.joint_pos_deg),
        (&a.joint_vel_deg_s, &b.joint_vel_deg_s),
        (&a.tip_pos_m, &b.tip_pos_m),
        (&a.tip_vel_m_s, &b.tip_vel_m_s),
    ]
}

#[test]
fn table2_has_the_papers_shape() {
    let mut seen = Vec::new();
    let table = run(&mut |_, _| {}, &mut |s, out| {
        seen.push((s.name.clone(), out.samples.len(), out.stats.flags));
        Ok(())
    })
    .unwrap();
    assert_eq!(
        seen.iter()
            .map(|(n, c, _)| (n.as_str(), *c))
            .collect::<Vec<_>>(),
        [
            ("paper-case1", 3000),
            ("paper-case2", 3000),
            ("paper-case3", 3000)
        ]
    );
    assert!(
        seen.iter().all(|(_, _, flags)| *flags == 0),
        "no controller flags: {seen:?}"
    );
    for c in &table.checks {
        assert!(c.pass, "{}: {}", c.what, c.value);
    }
    // Beyond the checks: case 2 is worse than case 1 in every joint's peak
    // position error, and the compensator (case 3) brings joint 1 back
    // within a factor of two of case 1, as in the paper.
    let (c1, c2, c3) = (&table.ours[0], &table.ours[1], &table.ours[2]);
    for i in 0..3 {
        assert!(c2.joint_pos_deg.peak[i] > c1.joint_pos_deg.peak[i]);
    }
    assert!(c3.joint_pos_deg.peak[0] < 2.0 * c1.joint_pos_deg.peak[0]);
    assert_eq!(table.paper[1].tip_pos_m.peak, PAPER[1].tip_pos_m.peak);
    let md = table.to_markdown();
    assert!(
        md.contains("| tip pos. error (m) | ex |") && !md.contains("FAILS"),
        "{md}"
    );
}

#[test]
fn table2_on_a_finer_plant_keeps_the_shape_and_barely_moves() {
    // The plant at NE = 8 (generalized-alpha), the controller's model at
    // the cases' NE = 2: the controller reads the plant at its own nodes.
    let coarse = run(&mut |_, _| {}, &mut |_, _| Ok(())).unwrap();
    let mut seen = Vec::new();
    let fine = run_on(8, &mut |_, _| {}, &mut |s, out| {
        seen.push((s.meshes(), out.samples[0].n_flex, out.stats.flags));
        Ok(())
    })
    .unwrap();
    assert_eq!(seen, [((8, 2), 64, 0); 3]);
    assert!(
        fine.meshes.contains("plant NE = 8, model NE = 2"),
        "{}",
        fine.meshes
    );
    for c in &fine.checks {
        assert!(c.pass, "{}: {}", c.what, c.value);
    }
    // Measured: no peak moves by more than 0.09 % (docs/results.md); 1 %
    // is the bound here.
    for c in 0..3 {
        let (a, b) = (&coarse.ours[c], &fine.ours[c]);
        for (x, y) in rows(a, b) {
            for i in 0..3 {
                let rel = (y.peak[i] - x.peak[i]).abs() / x.peak[i];
                assert!(rel < 0.01, "case {}: {} vs {}", c + 1, x.peak[i], y.peak[i]);
            }
        }
    }
}

#[test]
fn table2_with_the_f32_law_is_the_f64_laws_to_a_micrometre() {
    // The f32 law (Controller<2, 19, 16, f32>) on the same f64 plant:
    // every peak and final error of Table 2 within 1e-4 of the f64 law's
    // peak of the same row and axis (a final value is one sample of a
    // signal whose scale is its peak). Measured (docs/embedding.md): at
    // most 2.6e-5 of the peak; relative to its own value a final can move
    // more (case 3: a final of 4.90e-3 moved by 1.6e-6, 3.2e-4 of it). The
    // tip errors move by at most 3e-8 m.
    let double = run(&mut |_, _| {}, &mut |_, _| Ok(())).unwrap();
    let mut flags = Vec::new();
    let single = run_as(2, Scalar::F32, &mut |_, _| {}, &mut |_, out| {
        flags.push(out.stats.flags);
        Ok(())
    })
    .unwrap();
    assert_eq!(flags, [0; 3], "no controller flags with the f32 law");
    assert!(single.meshes.contains("f32 law"), "{}", single.meshes);
    for c in &single.checks {
        assert!(c.pass, "f32 law: {}: {}", c.what, c.value);
    }
    let mut worst = 0.0f64;
    for c in 0..3 {
        let (a, b) = (&double.ours[c], &single.ours[c]);
        for (x, y) in rows(a, b) {
            for i in 0..3 {
                let scale = x.peak[i];
                for (p, q) in [(x.peak[i], y.peak[i]), (x.r#final[i], y.r#final[i])] {
                    let d = (p - q).abs() / scale;
                    worst = worst.max(d);
                    assert!(d <= 1e-4, "case {}: f64 {p}, f32 {q}, peak {scale}", c + 1);
                }
            }
        }
    }
    eprintln!("largest difference, relative to the peak: {worst:e}");
}
