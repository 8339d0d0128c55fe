//! The paper's Table 2 reproduced: the shape the issue asks for, from the
//! three built-in cases run offline (3 s each at 1 kHz, NE = 2), and on a
//! plant of NE = 8 under the same NE = 2 model.

use flexloop::table2::{PAPER, run, run_on};

#[test]
fn table2_has_the_papers_shape() {
    let mut seen = Vec::new();
    let table = run(&mut |_, _| {}, &mut |s, out| {
        seen.push((s.name.clone(), out.samples.len(), out.flags));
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
        seen.push((s.meshes(), out.samples[0].n_flex, out.flags));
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
        for (x, y) in [
            (&a.joint_pos_deg, &b.joint_pos_deg),
            (&a.joint_vel_deg_s, &b.joint_vel_deg_s),
            (&a.tip_pos_m, &b.tip_pos_m),
            (&a.tip_vel_m_s, &b.tip_vel_m_s),
        ] {
            for i in 0..3 {
                let rel = (y.peak[i] - x.peak[i]).abs() / x.peak[i];
                assert!(rel < 0.01, "case {}: {} vs {}", c + 1, x.peak[i], y.peak[i]);
            }
        }
    }
}
