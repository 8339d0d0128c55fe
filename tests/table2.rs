//! The paper's Table 2 reproduced: the shape the issue asks for, from the
//! three built-in cases run offline (3 s each at 1 kHz, NE = 2).

use flexloop::table2::{PAPER, run};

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
