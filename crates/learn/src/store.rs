//! The experience store of one actuator: every past run's data as per-(run, vertex) sufficient
//! statistics with prefix sums, plus the live run's raw recent points.
//!
//! Layout. A finished run $i$ that visited path vertices $v_{min}..=v_{max}$ is kept as
//! `prefix[j]` $= \sum_{v < v_{min} + j} S_i^v$ for $j = 0..=v_{max} - v_{min} + 1$, where
//! $S_i^v$ are the [`SuffStats`] of its points at vertex $v$ ($\mathcal D_i^v$ of the paper).
//! A window of vertices $[v_0, v_1)$ is then `prefix[b] - prefix[a]` with $a, b$ the window
//! clamped to the run's span: O(1) whatever its length. Points without a vertex only count in
//! the run's total, which is also the candidate experience when the live data or the run has no
//! vertices at all ([`Section::Whole`]).
//!
//! Memory. A past run costs 64 bytes (one `SuffStats<2>`: 8 doubles) per visited vertex plus
//! about 100 bytes of bookkeeping, independent of how many samples it had (a 65 m path at
//! 0.25 m per vertex: about 17 kB per run and actuator). Raw points are kept only for the live
//! run (32 bytes per sample: $\mathbf x$, $y$ as `f64`, the vertex as `u32`, padded) and
//! dropped by [`ExperienceStore::finish_run`]; the similarity test needs raw points only of the
//! live run, past runs enter it through their statistics.

use fastslow_blr::SuffStats;
use nalgebra::Vector2;

/// Most vertices one run may span in a store (about a million: 260 km at 0.25 m, 64 MiB of
/// statistics per actuator); a sample further away is refused ([`ExperienceStore::push`]).
pub const MAX_RUN_SPAN: u32 = 1 << 20;

/// One live data point of one actuator: regressor, rate target, path vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LivePoint {
    /// Regressor $\mathbf x = [u^{cmd}, \text{state}]$.
    pub x: Vector2<f64>,
    /// Target $y$ (the rate).
    pub y: f64,
    /// Path vertex of the sample, if known.
    pub vertex: Option<u32>,
}

/// Which part of a past run is candidate experience.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// The half-open vertex window $[v_0, v_1)$ (empty when $v_0 \ge v_1$).
    Vertices(u32, u32),
    /// The whole run (no path windowing: data without vertices).
    Whole,
}

/// One prefix sum on its own 64-byte cache line: a window lookup touches exactly two lines
/// (an unaligned 64-byte `SuffStats<2>` would often straddle two each).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(align(64))]
struct Line(SuffStats<2>);

/// A finished run's statistics.
#[derive(Debug, Clone, PartialEq)]
struct StoredRun {
    /// Run id: the number of runs finished or discarded before it ([`ExperienceStore::run_id`]).
    id: u64,
    /// First vertex of the span (`prefix[0]` is the empty sum before it).
    offset: u32,
    /// Prefix sums over the vertex span; empty when the run had no vertex at all.
    prefix: Vec<Line>,
    /// All of the run's points, with or without vertex.
    total: SuffStats<2>,
}

/// The live run being recorded.
#[derive(Debug, Clone, Default)]
struct LiveRun {
    /// Per-vertex statistics, index = vertex − `offset`.
    per_vertex: Vec<SuffStats<2>>,
    offset: u32,
    total: SuffStats<2>,
    /// Ring buffer of the newest `capacity` points.
    recent: Vec<LivePoint>,
    /// Index in `recent` of the oldest point once the buffer is full.
    head: usize,
}

/// Experience of one actuator: the past runs (statistics) and the live run (statistics and its
/// newest raw points).
#[derive(Debug, Clone)]
pub struct ExperienceStore {
    runs: Vec<StoredRun>,
    live: LiveRun,
    capacity: usize,
    /// Bumped whenever the stored runs change, so caches over them know when to refit.
    generation: u64,
    /// Bumped at every start of a live run.
    live_serial: u64,
    /// Points pushed into the live run since it started.
    live_pushes: u64,
    /// Id of the next run to finish (runs finished or discarded so far).
    next_id: u64,
    /// Bumped when the stored runs are replaced (import), not when one is appended.
    epoch: u64,
}

impl ExperienceStore {
    /// An empty store that keeps the newest `n_recent` live points (at least 1).
    pub fn new(n_recent: usize) -> Self {
        Self {
            runs: Vec::new(),
            live: LiveRun::default(),
            capacity: n_recent.max(1),
            generation: 0,
            live_serial: 0,
            live_pushes: 0,
            next_id: 0,
            epoch: 0,
        }
    }

    /// A counter that changes only when the stored runs are replaced
    /// ([`ExperienceStore::import`]): while it is unchanged, runs are only ever appended, so a
    /// cache over runs `0..n` stays valid for them.
    pub fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Past run `run`'s prefix sum at vertex `v` clamped to its span: the statistics of its
    /// points at vertices below `v` (zero for a run without vertices or an unknown run).
    /// [`ExperienceStore::window`]`(run, v0, v1)` is `prefix_at(run, v1) - prefix_at(run, v0)`
    /// for `v0 < v1` (bit for bit: an empty clamped window is `x - x = 0`).
    pub fn prefix_at(&self, run: usize, v: u32) -> SuffStats<2> {
        match self.runs.get(run) {
            Some(r) if !r.prefix.is_empty() => {
                let last = r.prefix.len() - 1;
                r.prefix[(v.saturating_sub(r.offset) as usize).min(last)].0
            }
            _ => SuffStats::zero(),
        }
    }

    /// The vertex just past past run `run`'s span (`None` without vertices): for every
    /// `v >= ` it, [`ExperienceStore::prefix_at`] is the run's whole span.
    pub fn span_end(&self, run: usize) -> Option<u64> {
        self.runs
            .get(run)
            .filter(|r| !r.prefix.is_empty())
            .map(|r| u64::from(r.offset) + (r.prefix.len() - 1) as u64)
    }

    /// A counter that changes whenever the stored runs change (a run finished or imported):
    /// anything computed from the stored runs alone stays valid while it is unchanged.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// `(live run serial, points pushed into it)`: the serial changes at every start of a live
    /// run, the count at every accepted [`ExperienceStore::push`], so the recent window is the
    /// newest `min(count, n_recent)` points of that run.
    pub fn live_stamp(&self) -> (u64, u64) {
        (self.live_serial, self.live_pushes)
    }

    /// Number of finished (stored) runs.
    pub fn n_runs(&self) -> usize {
        self.runs.len()
    }

    /// Discards the live run's data (a new run starts).
    pub fn start_run(&mut self) {
        self.live = LiveRun::default();
        self.live.recent.reserve(self.capacity);
        self.live_serial = self.live_serial.wrapping_add(1);
        self.live_pushes = 0;
    }

    /// Records one live point.
    ///
    /// # Errors
    /// A non-finite regressor or target ([`crate::LearnError::NonFinite`]), a vertex that would
    /// make the run span more than [`MAX_RUN_SPAN`] vertices
    /// ([`crate::LearnError::InvalidArgument`]); nothing is recorded.
    pub fn push(&mut self, p: LivePoint) -> Result<(), crate::LearnError> {
        SuffStats::<2>::check_point(&p.x, p.y, 1.0).map_err(|_| crate::LearnError::NonFinite {
            what: "live sample",
        })?;
        // The per-vertex statistics are sized by the run's vertex span (vertices come from a
        // log): bound it before growing them.
        if let Some(v) = p.vertex
            && !self.live.per_vertex.is_empty()
        {
            let lo = u64::from(v.min(self.live.offset));
            let hi = (u64::from(self.live.offset) + self.live.per_vertex.len() as u64 - 1)
                .max(u64::from(v));
            if hi - lo + 1 > u64::from(MAX_RUN_SPAN) {
                return Err(crate::LearnError::InvalidArgument {
                    name: "vertex",
                    reason: format!(
                        "vertex {v} would make the run span {} vertices (at most {MAX_RUN_SPAN})",
                        hi - lo + 1
                    ),
                });
            }
        }
        let live = &mut self.live;
        live.total.add_point_unchecked(&p.x, p.y, 1.0);
        if let Some(v) = p.vertex {
            if live.per_vertex.is_empty() {
                live.offset = v;
            } else if v < live.offset {
                // Grow to the left (rare: the first samples of a run are usually the lowest).
                let extra = (live.offset - v) as usize;
                live.per_vertex
                    .splice(0..0, std::iter::repeat_n(SuffStats::zero(), extra));
                live.offset = v;
            }
            let idx = (v - live.offset) as usize;
            if idx >= live.per_vertex.len() {
                live.per_vertex.resize(idx + 1, SuffStats::zero());
            }
            live.per_vertex[idx].add_point_unchecked(&p.x, p.y, 1.0);
        }
        if live.recent.len() < self.capacity {
            live.recent.push(p);
        } else {
            live.recent[live.head] = p;
            live.head = (live.head + 1) % self.capacity;
        }
        self.live_pushes += 1;
        Ok(())
    }

    /// Moves the live run into the store (as run number [`ExperienceStore::n_runs`] before the
    /// call) and starts an empty live run. A run without any point is stored too, so run
    /// numbers stay aligned between actuators.
    pub fn finish_run(&mut self) -> usize {
        let live = std::mem::take(&mut self.live);
        let mut prefix = Vec::new();
        if !live.per_vertex.is_empty() {
            prefix.reserve_exact(live.per_vertex.len() + 1);
            let mut acc = SuffStats::zero();
            prefix.push(Line(acc));
            for s in &live.per_vertex {
                acc += *s;
                prefix.push(Line(acc));
            }
        }
        self.runs.push(StoredRun {
            id: self.next_id,
            offset: live.offset,
            prefix,
            total: live.total,
        });
        self.next_id += 1;
        self.generation = self.generation.wrapping_add(1);
        self.start_run();
        self.runs.len() - 1
    }

    /// Drops the live run without storing it (it was invalid); its id is used up, so the ids
    /// of later runs still count every run driven.
    pub fn discard_run(&mut self) {
        self.next_id += 1;
        self.start_run();
    }

    /// Id of past run `run` (its position among all runs finished or discarded), if stored.
    pub fn run_id(&self, run: usize) -> Option<u64> {
        self.runs.get(run).map(|r| r.id)
    }

    /// The stored runs as plain arrays (see [`StoreExport`]); the live run is not included.
    pub fn export(&self) -> StoreExport {
        StoreExport {
            schema_version: EXPERIENCE_SCHEMA_VERSION,
            next_id: self.next_id,
            runs: self
                .runs
                .iter()
                .map(|r| RunExport {
                    id: r.id,
                    first_vertex: r.offset,
                    prefix: r.prefix.iter().map(|l| stats_to_array(&l.0)).collect(),
                    total: stats_to_array(&r.total),
                })
                .collect(),
        }
    }

    /// Replaces the stored runs by those of `e` (validated first; on error the store is
    /// unchanged) and starts an empty live run.
    ///
    /// # Errors
    /// [`crate::LearnError::InvalidExperience`] naming the run and what is wrong: another
    /// schema version, ids not increasing or not below `next_id`, a non-finite value, prefix
    /// sums that do not start at zero or whose point count decreases, a negative total count, a
    /// vertex span past `u32::MAX`.
    pub fn import(&mut self, e: &StoreExport) -> Result<(), crate::LearnError> {
        let runs = validate_export(e)?;
        self.runs = runs;
        self.next_id = e.next_id;
        self.generation = self.generation.wrapping_add(1);
        self.epoch = self.epoch.wrapping_add(1);
        self.start_run();
        Ok(())
    }

    /// Statistics of past run `run` at vertices $[v_0, v_1)$; zero for an empty window, a window
    /// outside the run's span, a run without vertices, or an unknown run. O(1).
    pub fn window(&self, run: usize, v0: u32, v1: u32) -> SuffStats<2> {
        let Some(r) = self.runs.get(run) else {
            return SuffStats::zero();
        };
        if v0 >= v1 || r.prefix.is_empty() {
            return SuffStats::zero();
        }
        let last = r.prefix.len() - 1; // number of vertices in the span
        let clamp = |v: u32| (v.saturating_sub(r.offset) as usize).min(last);
        let (a, b) = (clamp(v0), clamp(v1));
        if a >= b {
            SuffStats::zero()
        } else {
            r.prefix[b].0 - r.prefix[a].0
        }
    }

    /// All of past run `run`'s points (zero for an unknown run).
    pub fn total(&self, run: usize) -> SuffStats<2> {
        self.runs.get(run).map_or_else(SuffStats::zero, |r| r.total)
    }

    /// True when past run `run` has per-vertex data.
    pub fn has_vertices(&self, run: usize) -> bool {
        self.runs.get(run).is_some_and(|r| !r.prefix.is_empty())
    }

    /// The candidate experience of past run `run` in `section`: the vertex window if both the
    /// section and the run have vertices, otherwise the whole run.
    pub fn section(&self, run: usize, section: Section) -> SuffStats<2> {
        match section {
            Section::Vertices(v0, v1) if self.has_vertices(run) => self.window(run, v0, v1),
            _ => self.total(run),
        }
    }

    /// Number of live points kept for the similarity test (at most `n_recent`).
    pub fn n_recent(&self) -> usize {
        self.live.recent.len()
    }

    /// The newest live points, oldest first.
    pub fn recent(&self) -> impl Iterator<Item = &LivePoint> + '_ {
        let (a, b) = self.live.recent.split_at(self.live.head);
        b.iter().chain(a.iter())
    }

    /// Statistics of every live point so far.
    pub fn live_total(&self) -> SuffStats<2> {
        self.live.total
    }

    /// The section spanned by the recent live points: $[\min v, \max v + 1)$ over those with a
    /// vertex, or [`Section::Whole`] when none has one.
    pub fn recent_section(&self) -> Section {
        let mut lo = u32::MAX;
        let mut hi = 0u32;
        for p in &self.live.recent {
            if let Some(v) = p.vertex {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        if lo == u32::MAX {
            Section::Whole
        } else {
            Section::Vertices(lo, hi.saturating_add(1))
        }
    }
}

/// Version of the layout of [`StoreExport`] and [`RunExport`]; bumped whenever a field or its
/// meaning changes, so a reader can refuse files it does not understand.
pub const EXPERIENCE_SCHEMA_VERSION: u32 = 1;

/// Names of the eight numbers of one [`SuffStats`] in the arrays of [`RunExport`], in order:
/// $X^TX$ row-major, $X^T\mathbf y$, $\mathbf y^T\mathbf y$, the point count.
pub const STATS_FIELDS: [&str; 8] = [
    "xtx_00", "xtx_01", "xtx_10", "xtx_11", "xty_0", "xty_1", "yty", "n",
];

/// One stored run of one actuator as plain numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct RunExport {
    /// Run id ([`ExperienceStore::run_id`]).
    pub id: u64,
    /// First vertex of the run's span.
    pub first_vertex: u32,
    /// Prefix sums over the span ([`STATS_FIELDS`] each): `prefix[j]` is the statistics of the
    /// run's points at vertices `first_vertex .. first_vertex + j`, so `prefix[0]` is zero and
    /// vertex `first_vertex + j` holds `prefix[j + 1] - prefix[j]`. Empty for a run without
    /// vertices. Kept as the prefix sums the store holds (not per-vertex differences), so that a
    /// round trip is bit-exact.
    pub prefix: Vec<[f64; 8]>,
    /// Statistics of all of the run's points, with or without vertex.
    pub total: [f64; 8],
}

/// The contents of one actuator's [`ExperienceStore`]: everything past runs contribute to
/// learning. Only valid runs are in a store (a discarded run never enters it; its id is
/// skipped). Live data are not exported: a run becomes experience when it finishes.
#[derive(Debug, Clone, PartialEq)]
pub struct StoreExport {
    /// [`EXPERIENCE_SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// Id the next finished run gets.
    pub next_id: u64,
    /// The runs in store order.
    pub runs: Vec<RunExport>,
}

fn stats_to_array(s: &SuffStats<2>) -> [f64; 8] {
    [
        s.xtlx[(0, 0)],
        s.xtlx[(0, 1)],
        s.xtlx[(1, 0)],
        s.xtlx[(1, 1)],
        s.xtly[0],
        s.xtly[1],
        s.ytly,
        s.sum_w,
    ]
}

fn array_to_stats(a: &[f64; 8]) -> SuffStats<2> {
    SuffStats {
        xtlx: nalgebra::Matrix2::new(a[0], a[1], a[2], a[3]),
        xtly: Vector2::new(a[4], a[5]),
        ytly: a[6],
        sum_w: a[7],
    }
}

fn validate_export(e: &StoreExport) -> Result<Vec<StoredRun>, crate::LearnError> {
    let bad =
        |run: Option<u64>, reason: String| crate::LearnError::InvalidExperience { run, reason };
    if e.schema_version != EXPERIENCE_SCHEMA_VERSION {
        return Err(bad(
            None,
            format!(
                "schema version {} (this build reads version {EXPERIENCE_SCHEMA_VERSION})",
                e.schema_version
            ),
        ));
    }
    let mut out = Vec::with_capacity(e.runs.len());
    let mut prev: Option<u64> = None;
    for r in &e.runs {
        let id = Some(r.id);
        if prev.is_some_and(|p| r.id <= p) {
            return Err(bad(id, "run ids are not increasing".into()));
        }
        if r.id >= e.next_id {
            return Err(bad(id, format!("id is not below next_id {}", e.next_id)));
        }
        prev = Some(r.id);
        if !r.total.iter().all(|v| v.is_finite()) {
            return Err(bad(id, "non-finite total statistics".into()));
        }
        if r.total[7] < 0.0 {
            return Err(bad(id, format!("negative point count {}", r.total[7])));
        }
        if let Some((j, _)) = r
            .prefix
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
        {
            return Err(bad(id, format!("non-finite prefix sum at index {j}")));
        }
        if let Some(first) = r.prefix.first()
            && first.iter().any(|&v| v != 0.0)
        {
            return Err(bad(id, "the first prefix sum is not zero".into()));
        }
        if let Some(j) = r.prefix.windows(2).position(|w| w[1][7] < w[0][7]) {
            return Err(bad(
                id,
                format!("point count decreases at prefix index {}", j + 1),
            ));
        }
        let span = r.prefix.len().saturating_sub(1) as u64;
        if u64::from(r.first_vertex) + span > u64::from(u32::MAX) + 1 {
            return Err(bad(id, "vertex span past u32::MAX".into()));
        }
        out.push(StoredRun {
            id: r.id,
            offset: r.first_vertex,
            prefix: r.prefix.iter().map(|p| Line(array_to_stats(p))).collect(),
            total: array_to_stats(&r.total),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &SuffStats<2>, b: &SuffStats<2>) -> bool {
        let d = *a - *b;
        let scale = 1.0 + a.ytly.abs() + b.ytly.abs() + a.xtlx.amax() + b.xtlx.amax();
        d.xtlx.amax() <= 1e-12 * scale
            && d.xtly.amax() <= 1e-12 * scale
            && d.ytly.abs() <= 1e-12 * scale
            && d.sum_w.abs() <= 1e-12 * scale
    }

    proptest! {
        /// Every window (including empty ones, windows past either end, and windows of runs
        /// whose first vertex is not the lowest) equals the direct sum over its points.
        #[test]
        fn windows_equal_direct_sums(
            runs in prop::collection::vec(
                prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, -5.0f64..5.0, prop::option::weighted(0.9, 3u32..12)), 0..40),
                1..4)
        ) {
            let mut store = ExperienceStore::new(30);
            for pts in &runs {
                store.start_run();
                for &(a, b, y, v) in pts {
                    store.push(LivePoint { x: Vector2::new(a, b), y, vertex: v }).unwrap();
                }
                store.finish_run();
            }
            prop_assert_eq!(store.n_runs(), runs.len());
            for (i, pts) in runs.iter().enumerate() {
                for v0 in 0..15u32 {
                    for v1 in 0..15u32 {
                        let mut direct = SuffStats::zero();
                        for &(a, b, y, v) in pts {
                            if v.is_some_and(|v| v0 <= v && v < v1) {
                                direct.add_point_unchecked(&Vector2::new(a, b), y, 1.0);
                            }
                        }
                        let w = store.window(i, v0, v1);
                        prop_assert!(close(&w, &direct), "run {} [{}, {}): {:?} vs {:?}", i, v0, v1, w, direct);
                    }
                }
                let mut total = SuffStats::zero();
                for &(a, b, y, _) in pts {
                    total.add_point_unchecked(&Vector2::new(a, b), y, 1.0);
                }
                prop_assert!(close(&store.total(i), &total));
                prop_assert!(close(&store.section(i, Section::Whole), &total));
            }
        }
    }

    #[test]
    fn exhaustive_small_run_and_edges() {
        let mut store = ExperienceStore::new(3);
        store.start_run();
        // Vertices 5, 5, 7, 4 (growing to the left), and one point without vertex.
        let pts = [(5, 1.0), (5, 2.0), (7, 3.0), (4, 4.0)];
        for &(v, y) in &pts {
            store
                .push(LivePoint {
                    x: Vector2::new(y, 1.0),
                    y,
                    vertex: Some(v),
                })
                .unwrap();
        }
        store
            .push(LivePoint {
                x: Vector2::new(1.0, 0.0),
                y: 9.0,
                vertex: None,
            })
            .unwrap();
        // The ring buffer keeps the newest three, oldest first.
        let ys: Vec<f64> = store.recent().map(|p| p.y).collect();
        assert_eq!(ys, vec![3.0, 4.0, 9.0]);
        assert_eq!(store.recent_section(), Section::Vertices(4, 8));
        assert_eq!(store.finish_run(), 0);
        assert_eq!(store.n_recent(), 0);
        let sum_y = |v0, v1| store.window(0, v0, v1).xtly[1];
        assert_eq!(sum_y(0, 100), 10.0);
        assert_eq!(sum_y(5, 6), 3.0);
        assert_eq!(sum_y(6, 7), 0.0);
        assert_eq!(sum_y(7, 8), 3.0);
        assert_eq!(sum_y(0, 5), 4.0);
        assert_eq!(sum_y(8, 100), 0.0);
        assert_eq!(sum_y(6, 5), 0.0);
        assert_eq!(store.window(0, 0, 100).sum_w, 4.0);
        assert_eq!(store.total(0).sum_w, 5.0);
        assert_eq!(store.window(1, 0, 100).sum_w, 0.0);
        assert!(
            store
                .push(LivePoint {
                    x: Vector2::new(f64::NAN, 0.0),
                    y: 0.0,
                    vertex: None
                })
                .is_err()
        );
    }
}
