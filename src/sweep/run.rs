//! Running a sweep on every core: check everything first (a refusal
//! writes nothing), then the points not yet in the results file, in
//! parallel, each appended as it finishes.

use super::grid::Grid;
use super::point::{Point, PointResult, run_point};
use super::store::{self, Key, Manifest, ResultsFile, key, point_key};
use crate::BadInput;
use crate::scenario::Scenario;
use anyhow::{Context, Result, anyhow};
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;

/// A sweep, checked and ready to run: [`prepare`] it, [`Prepared::run`]
/// it.
pub struct Prepared<'a> {
    base: &'a Scenario,
    grid: Grid,
    manifest: Manifest,
    done: Vec<PointResult>,
    todo: Vec<Point>,
    pool: rayon::ThreadPool,
}

/// Checks a sweep without writing anything: the grid, the base scenario,
/// that every point's scenario builds, and that `dir` is new or holds
/// this sweep (its rows are then kept). `jobs` threads (default: one per
/// core).
///
/// # Errors
/// [`BadInput`] for any of those.
pub fn prepare<'a>(
    base: &'a Scenario,
    grid: &Grid,
    dir: &Path,
    jobs: Option<usize>,
) -> Result<Prepared<'a>> {
    grid.validate().map_err(BadInput::wrap)?;
    base.to_config()
        .with_context(|| format!("the base scenario `{}`", base.name))
        .map_err(BadInput::wrap)?;
    if jobs == Some(0) {
        return Err(BadInput::wrap(anyhow!("--jobs must be at least 1")));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()?;
    let points = grid.points();
    // Every point's controller and plant build (the model scales they
    // refuse are refused here, not half-way through).
    pool.install(|| {
        points.par_iter().try_for_each(|p| {
            p.scenario(base).to_config().map(drop).with_context(|| {
                format!(
                    "the point mass x{}, stiffness x{}",
                    p.mass_scale, p.stiffness_scale
                )
            })
        })
    })
    .map_err(BadInput::wrap)?;
    let manifest = Manifest::new(base, grid);
    let done = store::check(dir, &manifest)?;
    let have: std::collections::HashSet<Key> = done.iter().map(key).collect();
    let todo = points
        .into_iter()
        .filter(|p| !have.contains(&point_key(p)))
        .collect();
    Ok(Prepared {
        base,
        grid: *grid,
        manifest,
        done,
        todo,
        pool,
    })
}

impl Prepared<'_> {
    /// Points in the grid.
    pub fn total(&self) -> usize {
        self.done.len() + self.todo.len()
    }

    /// Points already in the results file.
    pub fn done(&self) -> usize {
        self.done.len()
    }

    /// Threads the points run on.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Runs the points not done yet, appending each to `dir`'s
    /// `points.csv` (created with the manifest if new) as it finishes, and
    /// calling `finished` for it; returns every point's result in grid
    /// order.
    ///
    /// # Errors
    /// A file that cannot be written, or a point that fails (not a
    /// divergence, which is a result): the rows written so far stay.
    pub fn run(
        self,
        dir: &Path,
        finished: &(dyn Fn(&PointResult) + Sync),
    ) -> Result<Vec<PointResult>> {
        let file = Mutex::new(ResultsFile::open(dir, &self.manifest)?);
        let base = self.base;
        let new: Vec<PointResult> = self.pool.install(|| {
            self.todo
                .par_iter()
                .map(|p| {
                    let r = run_point(base, p)?;
                    file.lock()
                        .map_err(|_| anyhow!("a writer thread panicked"))?
                        .append(&r)?;
                    finished(&r);
                    Ok(r)
                })
                .collect::<Result<Vec<_>>>()
        })?;
        let mut by_key: HashMap<Key, PointResult> = self
            .done
            .into_iter()
            .chain(new)
            .map(|r| (key(&r), r))
            .collect();
        Ok(self
            .grid
            .points()
            .iter()
            .filter_map(|p| by_key.remove(&point_key(p)))
            .collect())
    }
}
