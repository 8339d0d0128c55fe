//! Interleaved measurement: every floor and loop runs in slices, round
//! robin, so that their ratios compare the same minutes; each kind's
//! slices are merged here from their histograms' counts (not from the
//! .hgrm text), with the spread of the per-slice percentiles.

use super::cyclictest;
use super::report::{Kind, Pct, Section, Spread};
use crate::results::{read_counts, write_counts};
use anyhow::{Context, Result, bail};
use flexloop_rt::LatencyHistogram;
use std::collections::BTreeMap;
use std::path::Path;

/// The directory name of a kind's rows.
pub fn tag(kind: Kind) -> &'static str {
    match kind {
        Kind::TimerFloor => "timer-floor",
        Kind::Cyclictest => "cyclictest",
        Kind::Iceoryx2 => "iceoryx2",
        Kind::Uds => "uds",
        Kind::Flexloop => "flexloop",
        Kind::FlexloopNullLaw => "flexloop-null-law",
    }
}

fn pct(p: flexloop_rt::Percentiles) -> Pct {
    Pct {
        p50: p.p50,
        p90: p.p90,
        p99: p.p99,
        p999: p.p999,
        p9999: p.p9999,
        max: p.max,
        count: p.count,
    }
}

/// The slices of one kind merged into one row written to `root/sub`: the
/// counts added, every histogram merged from its slices' counts
/// (cyclictest's from its 1 µs buckets), and, with more than one slice,
/// the spread of the per-slice p50 and p99.
pub fn merge(root: &Path, slices: &[Section], sub: &str) -> Result<Section> {
    let Some(first) = slices.first() else {
        bail!("nothing to merge into {sub}");
    };
    let dir = root.join(sub);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut latency_us = BTreeMap::new();
    if first.kind == Kind::Cyclictest {
        let mut h = cyclictest::Histogram::default();
        for s in slices {
            h.merge(&cyclictest::read(root, &s.dir)?);
        }
        latency_us.insert("wakeup".to_string(), h.pct());
    } else {
        for name in first.latency_us.keys() {
            let mut h = LatencyHistogram::new("merged");
            for s in slices {
                let path = root.join(&s.dir).join(format!("{name}.counts.json"));
                h.add_counts(&read_counts(&path)?);
            }
            latency_us.insert(name.clone(), pct(h.percentiles()));
            let hgrm = dir.join(format!("{name}.hgrm"));
            flexloop_files::write(&hgrm, h.to_hgrm().as_bytes())
                .with_context(|| format!("cannot write {}", hgrm.display()))?;
            write_counts(&dir.join(format!("{name}.counts.json")), &h)?;
        }
    }
    let mut spread = BTreeMap::new();
    if slices.len() > 1 {
        for name in latency_us.keys() {
            let per: Vec<&Pct> = slices
                .iter()
                .filter_map(|s| s.latency_us.get(name))
                .collect();
            let range = |f: fn(&Pct) -> f64| {
                per.iter()
                    .map(|p| f(p))
                    .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], v| {
                        [lo.min(v), hi.max(v)]
                    })
            };
            spread.insert(
                name.clone(),
                Spread {
                    slices: per.len(),
                    p50: range(|p| p.p50),
                    p99: range(|p| p.p99),
                },
            );
        }
    }
    let sum = |f: fn(&Section) -> u64| slices.iter().map(f).sum::<u64>();
    Ok(Section {
        kind: first.kind,
        wake: first.wake.clone(),
        cycles: sum(|s| s.cycles),
        deadline_misses: sum(|s| s.deadline_misses),
        skipped_periods: sum(|s| s.skipped_periods),
        stale: sum(|s| s.stale),
        latency_us,
        rt: first.rt.clone(),
        dir: sub.to_string(),
        spread,
        steal_ms: slices.iter().map(|s| s.steal_ms).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::write_hgrms;

    #[test]
    fn slices_merge_from_their_counts_with_their_spread() {
        let root = std::env::temp_dir().join(format!("flexloop-merge-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let mut slices = Vec::new();
        let mut all = LatencyHistogram::new("round_trip");
        for (i, base) in [10_000u64, 30_000].into_iter().enumerate() {
            let mut h = LatencyHistogram::new("round_trip");
            for v in 0..100 {
                h.record(base + v * 100);
                all.record(base + v * 100);
            }
            let sub = format!("slices/{i}/uds-event");
            std::fs::create_dir_all(root.join(&sub)).unwrap();
            write_hgrms(&root.join(&sub), std::slice::from_ref(&h)).unwrap();
            let mut latency_us = BTreeMap::new();
            latency_us.insert("round_trip".to_string(), pct(h.percentiles()));
            slices.push(Section {
                kind: Kind::Uds,
                wake: Some("event".into()),
                cycles: 100,
                deadline_misses: i as u64,
                skipped_periods: 0,
                stale: 1,
                latency_us,
                rt: serde_json::Value::Null,
                dir: sub,
                spread: BTreeMap::new(),
                steal_ms: 0.0,
            });
        }
        let m = merge(&root, &slices, "uds-event").unwrap();
        assert_eq!((m.cycles, m.deadline_misses, m.stale), (200, 1, 2));
        assert_eq!(m.latency_us["round_trip"], pct(all.percentiles()));
        let sp = m.spread["round_trip"];
        assert_eq!(sp.slices, 2);
        assert_eq!(
            sp.p50,
            [
                slices[0].latency_us["round_trip"].p50,
                slices[1].latency_us["round_trip"].p50
            ]
        );
        assert!(sp.p50[0] < 20.0 && sp.p50[1] > 30.0, "{sp:?}");
        assert!(root.join("uds-event/round_trip.hgrm").exists());
        assert!(root.join("uds-event/round_trip.counts.json").exists());
        let _ = std::fs::remove_dir_all(&root);
    }
}
