//! What the planning chain reports and keeps: the planners tried ([`PlanAttempt`]), a refusal
//! ([`Refusal`]), and where the finer grids' tables and maps are kept.

use std::path::PathBuf;
use std::sync::Arc;

use crate::arm::ArmModel;
use crate::escape::End;
use crate::grid::{CCell, GridSpec};
use crate::map::CSpaceMap;
use crate::plan::PlannerKind;
use crate::table::{Obtained, OcmemTable, TableError};

/// A planner that was tried and found nothing, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanAttempt {
    /// The planner.
    pub planner: PlannerKind,
    /// The grid it planned on.
    pub grid: GridSpec,
    /// Why it found nothing, in words.
    pub why: String,
}

impl std::fmt::Display for PlanAttempt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} on the {} grid found nothing: {}",
            planner_name(self.planner),
            grid_words(&self.grid),
            self.why
        )
    }
}

/// A grid's cell size in words: `5 cm × 5 cm × 2°`.
pub(crate) fn grid_words(g: &GridSpec) -> String {
    format!(
        "{} cm × {} cm × {}°",
        trim(g.dr_m * 100.0),
        trim(g.dz_m * 100.0),
        trim(g.dphi_rad().to_degrees())
    )
}

/// A figure with at most two decimals and no trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// Why no planner found a collision-free way although both ends are exactly free.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// The whole reason in words (objects and limits by name, positions in metres, no cells).
    pub message: String,
    /// What closes the way: obstacle names, then the arm's own limits in words, those bordering
    /// the most cells first.
    pub closed_by: Vec<String>,
    /// The end whose free region is enclosed (the smaller of the two regions).
    pub enclosed: End,
    /// The forbidden cells bordering that region (of `grid`), in index order.
    pub cells: Vec<CCell>,
    /// The grid of `cells` (the branch's own).
    pub grid: GridSpec,
    /// Every planner tried, in order, with its reason.
    pub attempts: Vec<PlanAttempt>,
}

/// Where the finer grids' tables are cached (the tables themselves hang off the branch
/// tables, [`OcmemTable::finer`], so every scene sharing a table shares its finer one).
#[derive(Debug, Default)]
pub(crate) struct FineGrids {
    /// The folder the tables are cached in (none: built in memory only).
    dir: Option<PathBuf>,
}

impl FineGrids {
    /// Tables cached in the folder `dir` (or in memory only).
    pub(crate) fn new(dir: Option<PathBuf>) -> Self {
        Self { dir }
    }

    /// The finer table of a branch's table, obtained on first use; with whether this call
    /// loaded (else built) it and the seconds it took, if it did.
    pub(crate) fn table(
        &self,
        arm: &ArmModel,
        coarse: &OcmemTable,
        progress: bool,
    ) -> Result<(Arc<OcmemTable>, Obtained), TableError> {
        coarse.finer(arm, self.dir.as_deref(), progress)
    }
}

/// A scene's finer-grid maps by branch index: a cache that a clone starts empty.
#[derive(Debug, Default)]
pub(crate) struct FineMaps(std::sync::Mutex<Vec<Option<Arc<CSpaceMap>>>>);

impl Clone for FineMaps {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl FineMaps {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Option<Arc<CSpaceMap>>>> {
        // A poisoned cache only means a planner panicked; its entries are whole maps.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(crate) fn get(&self, index: usize) -> Option<Arc<CSpaceMap>> {
        self.lock().get(index).cloned().flatten()
    }

    pub(crate) fn put(&self, index: usize, map: Arc<CSpaceMap>) {
        let mut v = self.lock();
        if v.len() <= index {
            v.resize(index + 1, None);
        }
        v[index] = Some(map);
    }

    /// Forgets every map (an obstacle changed).
    pub(crate) fn clear(&mut self) {
        self.lock().clear();
    }
}

/// A planner's name in words.
pub(crate) fn planner_name(k: PlannerKind) -> &'static str {
    match k {
        PlannerKind::Minpot => "MINPOT",
        PlannerKind::MinpotRefined => "refined MINPOT",
        PlannerKind::Optimal => "the optimal planner (A*)",
        PlannerKind::ExactLattice => "the lattice search in the exact geometry",
    }
}
