//! The Rust side of the peers benchmark (`bench/run.sh`): armcal's public API timed on the
//! poses and rows every peer gets, the results printed as JSON.
//!
//! ```text
//! armcal-bench-harness fk MACHINE.toml POSES.f64 OUT.json [SIZES]   FK: one pose, fk_batch, fk_batch_par
//! armcal-bench-harness identify ROWS OUT.json                      the criterion bench's 7-axis problem
//! armcal-bench-harness identify-points ROWS OUT.json               the same arm from instrument points
//! armcal-bench-harness monte-carlo TRIALS OUT.json                 its 300-row problem with a Monte Carlo
//! armcal-bench-harness clock                                       the core's clock, from a chain of adds
//! ```
//!
//! `POSES.f64` is raw little-endian f64, `dof` angles (rad) per pose, one pose after another
//! (numpy's `tofile`). Only `Chain::fk`, `fk_batch`, `fk_batch_par` and `identify` are called,
//! so a faster implementation behind them is picked up without a change here.

mod problem;

use armcal::conventions::Real;
use armcal::identify::{identify, ParamSelection, Unknown};
use armcal::kinematics::{Chain, Param};
use serde_json::{json, Value};
use std::error::Error;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

type Res<T> = Result<T, Box<dyn Error>>;

/// Seconds of work each timed figure gets at least (best of its repetitions is kept).
const MIN_TIME_S: f64 = 0.3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Err(e) = run(&args) {
        eprintln!("armcal-bench-harness: error: {e}");
        std::process::exit(1);
    }
}

fn run(args: &[String]) -> Res<()> {
    let arg = |i: usize| -> Res<&str> {
        args.get(i)
            .map(String::as_str)
            .ok_or_else(|| format!("missing argument {i}; see the module doc").into())
    };
    let (doc, out) = match arg(0)? {
        "fk" => {
            let sizes = match args.get(4) {
                Some(s) => parse_sizes(s)?,
                None => vec![100, 1_000, 10_000, 100_000, 1_000_000],
            };
            (fk(Path::new(arg(1)?), Path::new(arg(2)?), &sizes)?, arg(3)?)
        }
        "identify" => (
            identify_rows(problem::Problem::new(arg(1)?.parse()?)?)?,
            arg(2)?,
        ),
        "identify-points" => (
            identify_rows(problem::Problem::points(arg(1)?.parse()?)?)?,
            arg(2)?,
        ),
        "monte-carlo" => (monte_carlo(arg(1)?.parse()?)?, arg(2)?),
        "clock" => {
            println!("{}", json!({ "clock_ghz": clock_ghz() }));
            return Ok(());
        }
        other => return Err(format!("unknown command `{other}`").into()),
    };
    std::fs::write(out, serde_json::to_string_pretty(&doc)?)?;
    Ok(())
}

fn parse_sizes(s: &str) -> Res<Vec<usize>> {
    s.split(',')
        .map(|t| {
            t.trim()
                .parse::<usize>()
                .map_err(|e| format!("size `{t}`: {e}").into())
        })
        .collect()
}

/// The best time of `f` in seconds, over repetitions that add up to at least `MIN_TIME_S`
/// (and at least `min_reps`).
fn best_of<F: FnMut()>(min_reps: usize, f: F) -> (f64, usize) {
    best_of_for(min_reps, MIN_TIME_S, f)
}

/// [`best_of`] over at least `min_time_s` seconds: this shared 2-core machine's neighbours
/// make single runs of a few milliseconds vary by up to 2x, so the identification's best of
/// a few is not its best.
fn best_of_for<F: FnMut()>(min_reps: usize, min_time_s: f64, mut f: F) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut total = 0.0;
    let mut reps = 0;
    while reps < min_reps || total < min_time_s {
        let t = Instant::now();
        f();
        let dt = t.elapsed().as_secs_f64();
        best = best.min(dt);
        total += dt;
        reps += 1;
    }
    (best, reps)
}

fn read_poses(path: &Path, dof: usize) -> Res<Vec<f64>> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if bytes.len() % (8 * dof) != 0 {
        return Err(format!(
            "{}: not a whole number of {dof}-angle poses",
            path.display()
        )
        .into());
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|b| {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            f64::from_le_bytes(a)
        })
        .collect())
}

fn fk(machine: &Path, poses: &Path, sizes: &[usize]) -> Res<Value> {
    let m = armcal_io::machine_toml::read_machine(machine)?;
    let dof = m.dof();
    let chain = Chain::new(&m);
    let q_rad = read_poses(poses, dof)?;
    let n_all = q_rad.len() / dof;
    let n_max = sizes.iter().copied().max().unwrap_or(0);
    if n_all < n_max {
        return Err(format!("{} holds {n_all} poses, {n_max} wanted", poses.display()).into());
    }

    // one pose per call, over distinct poses (the loop overhead is part of the figure); short
    // loops as well as a long one, since on a shared machine a long loop is interrupted
    let mut single = Vec::new();
    for n_single in [100, 1_000, 100_000].map(|n: usize| n.min(n_all)) {
        let mut acc = 0.0;
        let (t, reps) = best_of(3, || {
            for q in q_rad[..n_single * dof].chunks_exact(dof) {
                acc += black_box(chain.fk(black_box(q)))[0];
            }
        });
        black_box(acc);
        single.push(json!({ "calls": n_single, "best_s": t, "reps": reps,
                            "ns_per_pose": 1e9 * t / n_single as f64 }));
    }

    let mut out = vec![[0.0; 3]; n_max];
    let mut batch = Vec::new();
    for &n in sizes {
        let q = &q_rad[..n * dof];
        let (t1, r1) = best_of(3, || chain.fk_batch(black_box(q), black_box(&mut out[..n])));
        let (tp, rp) = best_of(3, || {
            black_box(chain.fk_batch_par(black_box(q)));
        });
        batch.push(json!({
            "poses": n,
            "one_core_s": t1, "one_core_reps": r1,
            "parallel_s": tp, "parallel_reps": rp,
        }));
    }
    // the first poses' coordinates, for the peers' checks (full precision)
    chain.fk_batch(&q_rad[..n_max * dof], &mut out);
    let check: Vec<[f64; 3]> = out.iter().take(16).copied().collect();
    let batch_equals_single = out
        .iter()
        .zip(q_rad.chunks_exact(dof))
        .take(10_000)
        .all(|(o, q)| *o == chain.fk(q));
    Ok(json!({
        "machine": machine.display().to_string(),
        "dof": dof,
        "threads": rayon::current_num_threads(),
        "single": single,
        "batch": batch,
        "check_xyz_mm": check,
        "batch_equals_single": batch_equals_single,
    }))
}

/// An identification (the criterion bench's 7-axis problem, or its points-only variant), timed
/// on one thread and on the whole pool, with everything a reference implementation needs to
/// solve the same problem.
fn identify_rows(p: problem::Problem) -> Res<Value> {
    let opts = armcal::identify::IdentifyOptions::all(7);
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let result = one.install(|| identify(&p.nominal, &p.artefacts, &p.data, &opts))?;
    // the best time of `identify` with `opts` on `pool` (the default pool if `None`), and
    // the repetitions: at least 5, over at least 2 s
    let time = |opts: &armcal::identify::IdentifyOptions<'_>,
                pool: Option<&rayon::ThreadPool>|
     -> Res<(f64, usize)> {
        let mut err: Option<String> = None;
        let run = || identify(&p.nominal, &p.artefacts, &p.data, opts);
        let timed = best_of_for(5, 2.0, || {
            let r = match pool {
                Some(pool) => pool.install(run),
                None => run(),
            };
            if let Err(e) = r {
                err = Some(e.to_string());
            }
        });
        match err {
            Some(e) => Err(e.into()),
            None => Ok(timed),
        }
    };
    let (t_one, reps_one) = time(&opts, Some(&one))?;
    let (t_pool, reps_pool) = time(&opts, None)?;
    // the same identification given exactly the unknowns scipy is given (the machine
    // parameters the first run left free): the choice then has nothing to hold
    let free: Vec<Param> = result
        .params
        .iter()
        .filter(|r| !r.held)
        .filter_map(|r| match r.unknown {
            Unknown::Machine(q) => Some(q),
            _ => None,
        })
        .collect();
    let given = armcal::identify::IdentifyOptions {
        params: ParamSelection::of(&free, 7)?,
        ..armcal::identify::IdentifyOptions::all(7)
    };
    let same = one.install(|| identify(&p.nominal, &p.artefacts, &p.data, &given))?;
    let same_free = same.params.iter().filter(|r| !r.held).count();
    let max_diff = same
        .params
        .iter()
        .filter_map(|r| {
            let first = result.params.iter().find(|f| f.unknown == r.unknown)?;
            Some((r.value - first.value).abs() / first.std?.max(Real::MIN_POSITIVE))
        })
        .fold(0.0, Real::max);
    let (t_given_one, reps_given_one) = time(&given, Some(&one))?;
    let (t_given_pool, reps_given_pool) = time(&given, None)?;
    let mut doc = p.to_json(&result);
    doc["timing"] = json!({
        "one_thread_s": t_one, "one_thread_reps": reps_one,
        "pool_s": t_pool, "pool_reps": reps_pool, "pool_threads": rayon::current_num_threads(),
        "given": {
            "candidates": same.params.len(), "free": same_free,
            "max_diff_over_std": max_diff,
            "one_thread_s": t_given_one, "one_thread_reps": reps_given_one,
            "pool_s": t_given_pool, "pool_reps": reps_given_pool,
        },
    });
    Ok(doc)
}

/// The criterion bench's Monte Carlo: 300 rows, `trials` trials, with the noise model.
fn monte_carlo(trials: usize) -> Res<Value> {
    let p = problem::Problem::new(300)?;
    let opts = armcal::identify::IdentifyOptions {
        noise: Some(problem::noise()),
        monte_carlo: trials,
        ..armcal::identify::IdentifyOptions::all(7)
    };
    let plain = armcal::identify::IdentifyOptions {
        noise: Some(problem::noise()),
        ..armcal::identify::IdentifyOptions::all(7)
    };
    let result = identify(&p.nominal, &p.artefacts, &p.data, &opts)?;
    let mut err: Option<String> = None;
    let (t_mc, reps) = best_of(2, || {
        if let Err(e) = identify(&p.nominal, &p.artefacts, &p.data, &opts) {
            err = Some(e.to_string());
        }
    });
    let (t_plain, _) = best_of(3, || {
        if let Err(e) = identify(&p.nominal, &p.artefacts, &p.data, &plain) {
            err = Some(e.to_string());
        }
    });
    if let Some(e) = err {
        return Err(e.into());
    }
    let mut doc = p.to_json(&result);
    doc["timing"] = json!({
        "trials": trials,
        "with_monte_carlo_s": t_mc, "reps": reps,
        "without_monte_carlo_s": t_plain,
        "per_trial_s": (t_mc - t_plain) / trials.max(1) as f64,
        "pool_threads": rayon::current_num_threads(),
    });
    doc["noise"] = json!({
        "instrument_mm": problem::noise().instrument_mm,
        "encoder_arcsec": problem::noise().encoder_arcsec,
    });
    Ok(doc)
}

/// The core's clock while busy, GHz, from a chain of dependent f64 additions, assumed to take
/// 3 cycles each (AMD Zen 2, 3 and 4; see `bench/RESULTS.md`). Many short runs (about a millisecond, shorter than a time slice), the best kept,
/// so that a run the scheduler interrupted does not count on a shared machine.
fn clock_ghz() -> f64 {
    const ADDS: usize = 1_000_000;
    const ADD_LATENCY_CYCLES: f64 = 3.0;
    let (t, _) = best_of(400, || {
        let mut x = black_box(1.0f64);
        let d = black_box(1e-300f64);
        for _ in 0..ADDS / 8 {
            // eight dependent additions per iteration (the loop counter runs in parallel)
            x += d;
            x += d;
            x += d;
            x += d;
            x += d;
            x += d;
            x += d;
            x += d;
        }
        black_box(x);
    });
    ADDS as f64 * ADD_LATENCY_CYCLES / t / 1e9
}
