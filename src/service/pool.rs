//! The simulation pool: two lanes of rayon threads (never the tokio threads), each behind an
//! admission semaphore. A request that finds no place in its lane is refused at once (503 with
//! `Retry-After`); an admitted one waits for its turn, runs under the engine's wall-time
//! [`Budget`] (504 when it runs out) and frees its place when the job ends, or within a solver
//! step once nobody waits for its answer any more.
//!
//! * **single** — jobs of one simulation (a plain prediction, a batch item, a spacing train):
//!   `threads` workers, first come first served, `threads + queue` places.
//! * **sampled** — jobs of many simulations (an `uncertainty`, an enforcement): one job at a
//!   time on `threads` workers of their own, its samples spread over all of them, and as many
//!   places as the request timeout allows such jobs to finish in turn.
//!
//! A sampled job's parallel iterators take every thread of the pool they run on and give none
//! back until they end (rayon does not preempt), so on one shared pool a 1,000-sample request
//! held every worker for seconds while cheap requests waited or were refused. On a pool of
//! their own, the operating system shares the cores between the two lanes: a cheap request
//! runs beside the samples at once, and the samples use the whole machine while nothing else
//! runs. The sampled lane's workers run at a lower priority ([`sampled_nice`]), so that a
//! sampled job, however many workers it spreads over, weighs about as much as one single job.

use super::error::ServiceError;
use super::telemetry::names;
use crate::engine::{predict, Budget, Prediction, Scenario};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{oneshot, OwnedSemaphorePermit, Semaphore};

/// Which workers run a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// One simulation.
    Single,
    /// Many simulations (samples, enforcement runs), one such job at a time.
    Sampled,
}

impl Lane {
    /// The lane of a job that plans `work` simulations.
    pub fn for_work(work: usize) -> Self {
        if work > 1 {
            Lane::Sampled
        } else {
            Lane::Single
        }
    }

    /// The metrics label.
    pub fn name(self) -> &'static str {
        match self {
            Lane::Single => "single",
            Lane::Sampled => "sampled",
        }
    }
}

/// One lane's workers and places.
struct LaneState {
    threads: rayon::ThreadPool,
    places: Arc<Semaphore>,
    capacity: usize,
    /// Jobs running now.
    busy: Arc<AtomicUsize>,
}

/// How much nicer than the single lane's workers the sampled lane's are: each weighs about
/// 1/threads of a single-lane worker (the kernel's weights fall by 1.25 per nice step), so a
/// sampled job spread over all of them competes for the cores as one single simulation does: a
/// share per request, not per thread.
pub fn sampled_nice(threads: usize) -> i32 {
    ((threads.max(1) as f64).ln() / 1.25_f64.ln()).round().clamp(0.0, 19.0) as i32
}

impl LaneState {
    fn new(name: &'static str, threads: usize, capacity: usize, nice: i32) -> Result<Self, PoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(move |i| format!("ptc-{name}-{i}"))
            .panic_handler(|_| tracing::error!("a simulation worker panicked"))
            .start_handler(move |_| {
                // On Linux the calling thread's own priority. A worker that cannot lower it
                // only weighs as much as a single one (the lanes then share by thread count).
                if nice > 0 {
                    if let Err(e) = rustix::process::nice(nice) {
                        tracing::warn!(error = %e, "a sampled-lane worker could not lower its priority");
                    }
                }
            })
            .build()?;
        Ok(Self {
            threads: pool,
            places: Arc::new(Semaphore::new(capacity)),
            capacity,
            busy: Arc::new(AtomicUsize::new(0)),
        })
    }

    fn admitted(&self) -> usize {
        self.capacity - self.places.available_permits()
    }
}

/// Shared simulation pool.
pub struct Pool {
    single: LaneState,
    sampled: LaneState,
    /// The one sampled job running; the others wait for it in order (tokio's semaphore is fair).
    sampled_turn: Arc<Semaphore>,
    n_threads: usize,
    budget: Duration,
    retry_after_s: u64,
    simulations: Arc<AtomicU64>,
}

/// Error building the pool.
#[derive(Debug, thiserror::Error)]
#[error("building the simulation thread pool: {0}")]
pub struct PoolBuildError(#[from] rayon::ThreadPoolBuildError);

/// Proof of admission, held for the life of one or more simulations.
pub struct Admission(OwnedSemaphorePermit);

impl Admission {
    /// Number of simulation places this admission holds.
    pub fn places(&self) -> usize {
        self.0.num_permits()
    }
}

/// Sampled jobs that can be admitted at once: the one running and those that can still finish
/// in turn, each within its budget, before the request timeout (at least one).
pub fn sampled_places(budget: Duration, request_timeout: Duration) -> usize {
    let budget_s = budget.as_secs_f64().max(1e-3);
    ((request_timeout.as_secs_f64() / budget_s).floor() as usize).max(1)
}

/// What a job holds while it waits for a worker: its place (and in the sampled lane its turn).
type Held<G> = Arc<std::sync::Mutex<Option<(G, Option<OwnedSemaphorePermit>)>>>;

/// Cancels a job when dropped: the future waiting for the job is dropped when its client goes
/// away or the request timeout answers 504. A running job then stops at its next deadline
/// check (a solver step) instead of running on for nobody; a job still waiting for a worker
/// gives its place back at once, and is skipped when a worker reaches it.
struct CancelOnDrop<G> {
    budget: Budget,
    waiting: Held<G>,
}

impl<G> Drop for CancelOnDrop<G> {
    fn drop(&mut self) {
        self.budget.cancel();
        let held = self.waiting.lock().map(|mut h| h.take()).unwrap_or_else(|p| p.into_inner().take());
        drop(held);
    }
}

impl Pool {
    /// A pool of `threads` workers per lane: the single lane admits `threads + queue` jobs,
    /// the sampled lane [`sampled_places`] of `budget` within `request_timeout`.
    pub fn new(
        threads: usize,
        queue: usize,
        budget: Duration,
        request_timeout: Duration,
        retry_after_s: u64,
    ) -> Result<Self, PoolBuildError> {
        let threads = threads.max(1);
        Ok(Self {
            single: LaneState::new("sim", threads, threads + queue, 0)?,
            sampled: LaneState::new(
                "samples",
                threads,
                sampled_places(budget, request_timeout),
                sampled_nice(threads),
            )?,
            sampled_turn: Arc::new(Semaphore::new(1)),
            n_threads: threads,
            budget,
            retry_after_s,
            simulations: Arc::new(AtomicU64::new(0)),
        })
    }

    fn lane(&self, lane: Lane) -> &LaneState {
        match lane {
            Lane::Single => &self.single,
            Lane::Sampled => &self.sampled,
        }
    }

    fn overloaded(&self, lane: Lane) -> ServiceError {
        ServiceError::Overloaded { capacity: self.lane(lane).capacity, retry_after_s: self.retry_after_s }
    }

    fn try_take(&self, lane: Lane, n: usize) -> Result<Admission, ServiceError> {
        let n = u32::try_from(n).map_err(|_| self.overloaded(lane))?;
        self.lane(lane).places.clone().try_acquire_many_owned(n).map(Admission).map_err(|_| self.overloaded(lane))
    }

    /// Takes one place in the single lane now, or refuses with 503.
    pub fn try_admit(&self) -> Result<Admission, ServiceError> {
        self.try_take(Lane::Single, 1)
    }

    /// Takes a place for a job of `work` simulations in its lane ([`Lane::for_work`]) now, or
    /// refuses with 503. A job of many simulations takes one place of the sampled lane: its
    /// samples run on that lane's workers, so they leave the single lane's places to others.
    pub fn try_admit_work(&self, work: usize) -> Result<Admission, ServiceError> {
        self.try_take(Lane::for_work(work), 1)
    }

    /// Takes one place of `lane` now, or refuses with 503.
    pub fn try_admit_lane(&self, lane: Lane) -> Result<Admission, ServiceError> {
        self.try_take(lane, 1)
    }

    /// Takes up to `wanted` places of the single lane now (at least one), or refuses with 503.
    pub fn try_admit_up_to(&self, wanted: usize) -> Result<Admission, ServiceError> {
        let lane = &self.single;
        let n = wanted.clamp(1, lane.capacity).min(lane.places.available_permits().max(1));
        self.try_take(Lane::Single, n)
    }

    /// Runs one simulation (with its samples, if it has any) on the pool under the configured
    /// budget, holding `guard` (an [`Admission`], or a batch's share of one) until the job
    /// finishes or is cancelled.
    pub async fn simulate<G: Send + 'static>(&self, scenario: Scenario, guard: G) -> Result<Prediction, ServiceError> {
        let lane = if scenario.uncertainty.is_some() { Lane::Sampled } else { Lane::Single };
        let p = self.run_job(lane, move |budget| predict(&scenario, budget), guard).await?;
        if let Some(d) = &p.distribution {
            let (samples, simulated) = (d.samples as u64, d.sampling.simulated as u64);
            metrics::counter!(names::SAMPLES).increment(samples);
            metrics::counter!(names::SAMPLES_SCREENED_OUT).increment(samples.saturating_sub(simulated));
        }
        Ok(p)
    }

    /// Runs `job` on `lane`'s workers with a fresh budget, containing a panic (answered as an
    /// internal error, the place freed and the worker kept). A job may use its lane's other
    /// threads (rayon's parallel iterators inside it run there, not on a global pool). Dropping
    /// the returned future (the client went away, or the request timed out) cancels the job:
    /// it stops at its next deadline check, or does not start if it is still waiting.
    pub async fn run_job<G, F, T>(&self, lane: Lane, job: F, guard: G) -> Result<T, ServiceError>
    where
        G: Send + 'static,
        T: Send + 'static,
        F: FnOnce(&Budget) -> Result<T, crate::engine::EngineError> + Send + 'static,
    {
        let submitted = Instant::now();
        let turn = match lane {
            Lane::Sampled => Some(
                self.sampled_turn
                    .clone()
                    .acquire_owned()
                    .await
                    .map_err(|_| ServiceError::Internal("sampled lane closed".to_string()))?,
            ),
            Lane::Single => None,
        };
        // The deadline is set when the job starts; the flag is shared from now on.
        let cancel =
            CancelOnDrop { budget: Budget::unlimited(), waiting: Arc::new(std::sync::Mutex::new(Some((guard, turn)))) };
        let (flag, waiting) = (cancel.budget.clone(), cancel.waiting.clone());
        let (tx, rx) = oneshot::channel();
        let state = self.lane(lane);
        let busy = state.busy.clone();
        let simulations = self.simulations.clone();
        let budget_d = self.budget;
        let span = tracing::Span::current();
        state.threads.spawn(move || {
            let _entered = span.enter();
            let held = waiting.lock().map(|mut h| h.take()).unwrap_or_else(|p| p.into_inner().take());
            let Some(held) = held else {
                // Its client left while it waited (and its place was given back then).
                metrics::counter!(names::CANCELLED, "lane" => lane.name()).increment(1);
                return;
            };
            metrics::histogram!(names::QUEUE_WAIT_SECONDS, "lane" => lane.name())
                .record(submitted.elapsed().as_secs_f64());
            busy.fetch_add(1, Ordering::SeqCst);
            simulations.fetch_add(1, Ordering::SeqCst);
            let started = Instant::now();
            let mut budget = flag;
            budget.deadline = Some(started + budget_d);
            let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(&budget)));
            let elapsed = started.elapsed();
            // Simulations, not jobs: an enforcement or a sampled prediction runs many.
            for (fidelity, n) in budget.runs_by_fidelity() {
                if n > 0 {
                    metrics::counter!(names::SIMULATIONS, "fidelity" => fidelity.name()).increment(n as u64);
                }
            }
            let cancelled = budget.is_cancelled();
            let outcome = match &result {
                Ok(Err(crate::engine::EngineError::Budget { .. })) if cancelled => "cancelled",
                Ok(Ok(_)) => "ok",
                Ok(Err(crate::engine::EngineError::Budget { .. })) => "budget",
                _ => "error",
            };
            if outcome == "cancelled" {
                metrics::counter!(names::CANCELLED, "lane" => lane.name()).increment(1);
            }
            metrics::histogram!(names::SIMULATION_SECONDS, "outcome" => outcome).record(elapsed.as_secs_f64());
            tracing::debug!(elapsed_ms = elapsed.as_secs_f64() * 1e3, outcome, lane = lane.name(), "job finished");
            busy.fetch_sub(1, Ordering::SeqCst);
            // Free the place before answering, so a client that has its answer finds it free.
            drop(held);
            let result = match result {
                // Nobody waits for this answer any more.
                Ok(Err(crate::engine::EngineError::Budget { .. })) if cancelled => Err(ServiceError::RequestTimeout),
                // A budget error names one run's steps; the client's question is the request's
                // work, which may be many runs.
                Ok(Err(crate::engine::EngineError::Budget { .. })) => Err(ServiceError::SimulationBudget(format!(
                    "the request's work ran past its {} s wall-time budget after {} simulation(s) had started",
                    budget_d.as_secs_f64(),
                    budget.runs_started()
                ))),
                Ok(r) => r.map_err(ServiceError::from),
                Err(_) => Err(ServiceError::Internal("the simulation panicked".to_string())),
            };
            // The receiver may be gone (client disconnected); the place is freed either way.
            let _ = tx.send(result);
        });
        let answer =
            rx.await.map_err(|_| ServiceError::Internal("simulation worker dropped its answer".to_string()))?;
        // Answered: dropping `cancel` now only flags a finished job.
        drop(cancel);
        answer
    }

    /// Worker threads per lane.
    pub fn threads(&self) -> usize {
        self.n_threads
    }

    /// Places of the single lane: threads plus queue.
    pub fn capacity(&self) -> usize {
        self.single.capacity
    }

    /// Places of the sampled lane: the job running and those waiting for it.
    pub fn sampled_capacity(&self) -> usize {
        self.sampled.capacity
    }

    /// Jobs running now, both lanes.
    pub fn busy(&self) -> usize {
        self.single.busy.load(Ordering::SeqCst) + self.sampled.busy.load(Ordering::SeqCst)
    }

    /// Places taken in both lanes (running, waiting for a thread, or reserved by a batch).
    pub fn admitted(&self) -> usize {
        self.single.admitted() + self.sampled.admitted()
    }

    /// Admitted jobs not yet running, both lanes.
    pub fn queue_depth(&self) -> usize {
        self.admitted().saturating_sub(self.busy())
    }

    /// Simulation jobs started since the pool was built.
    pub fn simulations_started(&self) -> u64 {
        self.simulations.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(threads: usize, queue: usize, budget_s: u64) -> Pool {
        Pool::new(threads, queue, Duration::from_secs(budget_s), Duration::from_secs(60), 2).unwrap()
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panicking_simulation_is_contained_and_its_place_freed() {
        let pool = pool(1, 0, 5);
        let place = pool.try_admit().unwrap();
        let r: Result<Prediction, _> = pool.run_job(Lane::Single, |_| panic!("injected fault"), place).await;
        assert!(matches!(r, Err(ServiceError::Internal(_))), "a panic answers 500");
        assert_eq!(pool.admitted(), 0, "the place is free again");
        assert_eq!(pool.busy(), 0);
        // The worker is still there: the next simulation runs.
        let s = crate::engine::Scenario::seed_notch(
            vec![crate::engine::vehicle::VehicleParams::locomotive_sd90mac()],
            30.0,
            0.3,
            1,
        );
        let next = pool.simulate(s, pool.try_admit().unwrap()).await;
        assert!(next.is_ok_and(|p| p.stopped), "the next request is served");
    }

    #[test]
    fn admission_refuses_beyond_capacity_and_frees_on_drop() {
        let pool = pool(1, 1, 1);
        let a = pool.try_admit().unwrap();
        let b = pool.try_admit().unwrap();
        match pool.try_admit() {
            Err(ServiceError::Overloaded { capacity: 2, retry_after_s: 2 }) => {}
            other => panic!("expected 503, got {:?}", other.map(|_| ())),
        }
        drop(a);
        assert_eq!(pool.admitted(), 1);
        drop(b);
        let many = pool.try_admit_up_to(10).unwrap();
        assert_eq!(many.places(), 2);
        assert!(pool.try_admit_up_to(1).is_err());
        // A job of many simulations goes to the sampled lane: the single lane is full, yet it
        // is admitted, and it takes one place there, not the whole pool.
        let sampled = pool.try_admit_work(1000).unwrap();
        assert_eq!(sampled.places(), 1);
        drop(many);
        assert_eq!(pool.try_admit_up_to(1).unwrap().places(), 1);
        assert_eq!(pool.try_admit_work(1).unwrap().places(), 1, "a single job beside the sampled one");
        drop(sampled);
    }

    #[test]
    fn a_sampled_job_weighs_about_one_single_job() {
        assert_eq!(sampled_nice(1), 0);
        // 1.25^3 = 1.95: two workers at nice 3 weigh 1.02 single workers.
        assert_eq!(sampled_nice(2), 3);
        assert_eq!(sampled_nice(4), 6);
        assert_eq!(sampled_nice(16), 12);
        assert_eq!(sampled_nice(100_000), 19);
    }

    #[test]
    fn the_sampled_lane_holds_what_finishes_within_the_request_timeout() {
        let s = |budget_s: f64, timeout_s: f64| {
            sampled_places(Duration::from_secs_f64(budget_s), Duration::from_secs_f64(timeout_s))
        };
        assert_eq!(s(20.0, 60.0), 3, "one running, two waiting: the last ends by 60 s");
        assert_eq!(s(20.0, 59.0), 2);
        assert_eq!(s(20.0, 10.0), 1, "at least the one running");
        assert_eq!(pool(2, 0, 20).sampled_capacity(), 3);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_dropped_job_is_cancelled_and_its_place_freed() {
        let pool = Arc::new(pool(1, 0, 30));
        let place = pool.try_admit().unwrap();
        let p = pool.clone();
        // A job that runs until its budget is cancelled (or 30 s pass).
        let waiting = tokio::spawn(async move {
            p.run_job(
                Lane::Single,
                |b: &Budget| {
                    while !b.is_cancelled() && b.deadline.is_some_and(|d| Instant::now() < d) {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    Err::<(), _>(crate::engine::EngineError::Budget { steps: 0, simulated_s: 0.0 })
                },
                place,
            )
            .await
        });
        while pool.busy() == 0 {
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        waiting.abort();
        let t0 = Instant::now();
        while pool.admitted() > 0 {
            assert!(t0.elapsed() < Duration::from_secs(1), "not freed within 1 s of the drop");
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        assert_eq!(pool.busy(), 0);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_job_dropped_while_queued_gives_its_place_back_at_once() {
        let pool = Arc::new(pool(1, 1, 30));
        let hold = |b: &Budget| {
            while !b.is_cancelled() && b.deadline.is_some_and(|d| Instant::now() < d) {
                std::thread::sleep(Duration::from_millis(1));
            }
            Err::<(), _>(crate::engine::EngineError::Budget { steps: 0, simulated_s: 0.0 })
        };
        let (p, q) = (pool.clone(), pool.clone());
        let (a, b) = (pool.try_admit().unwrap(), pool.try_admit().unwrap());
        let running = tokio::spawn(async move { p.run_job(Lane::Single, hold, a).await });
        while pool.busy() == 0 {
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        let queued = tokio::spawn(async move { q.run_job(Lane::Single, hold, b).await });
        tokio::time::sleep(Duration::from_millis(20)).await;
        assert_eq!((pool.busy(), pool.admitted()), (1, 2), "one running, one waiting for the worker");
        queued.abort();
        let _ = queued.await;
        assert_eq!(pool.admitted(), 1, "the waiting job's place is back while the worker is still busy");
        running.abort();
        let t0 = Instant::now();
        while pool.admitted() > 0 || pool.busy() > 0 {
            assert!(t0.elapsed() < Duration::from_secs(1), "not freed within 1 s of the drop");
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
    }
}
