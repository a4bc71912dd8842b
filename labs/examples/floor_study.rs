//! Dumps the venue localizer's floor over each test walk of a dataset folder (eval-floor's
//! split, `--venue DIR --floor unknown`, start at the first waypoint unless `START=unknown`,
//! seed 0 unless `SEED=s`) as CSV on stdout, for studying the floor evidence:
//!
//!     cargo run --release -p lodestone-labs --example floor_study -- ../shared/data/ilc/site1 > floors.csv
//!
//! Rows `floor,trace,kind,t_s,est_floor,floor_probability,error_m,accuracy_m`: kind `E` an
//! estimate (its floor's ordinal and probability), `W` a scored waypoint (the estimate's floor
//! there, its position error and accuracy radius); `floor` is the walk's floor, `t_s` from the walk's first sample.
//! Settings as `NAME=VALUE` of `PhoneConfig` after the folder (JSON values).
use lodestone_mapping::eval::{FloorEvalOptions, FloorMode, Method, Start, eval_venue};

fn main() -> anyhow::Result<()> {
    let (paths, cfg) = lodestone_labs::study_args()?;
    let dir = paths.into_iter().next();
    let Some(dir) = dir else { anyhow::bail!("usage: floor_study VENUE_DIR [NAME=VALUE]...") };
    let start =
        if std::env::var("START").is_ok_and(|s| s == "unknown") { Start::Unknown } else { Start::Waypoint };
    let opts = FloorEvalOptions {
        floor_dir: dir.clone(),
        test_every: 5,
        method: Method::Pf,
        start,
        threads: 2,
        config: cfg,
    };
    let pb = indicatif::ProgressBar::hidden();
    println!("floor,trace,kind,t_s,est_floor,floor_probability,error_m,accuracy_m");
    for (r, _) in eval_venue(&dir, FloorMode::Unknown, &opts, &pb)? {
        for t in &r.per_trace {
            let s = |ns: i64| (ns - t.t0_ns) as f64 * 1e-9;
            for e in &t.estimates {
                let f = e.floor.map_or(String::new(), |f| f.to_string());
                let p = e.floor_probability.map_or(String::new(), |p| format!("{p:.4}"));
                println!("{},{},E,{:.3},{f},{p},,", r.floor, t.trace, s(e.t_ns));
            }
            let scored = &t.waypoints[1..];
            let mut errors = t.errors_m.iter();
            for w in scored {
                let k = t.estimates.partition_point(|e| e.t_ns <= w.t_ns);
                let Some(e) = k.checked_sub(1).map(|i| &t.estimates[i]) else { continue };
                let f = e.floor.map_or(String::new(), |f| f.to_string());
                let err = errors.next().map_or(String::new(), |v| format!("{v:.3}"));
                println!("{},{},W,{:.3},{f},,{err},{:.3}", r.floor, t.trace, s(w.t_ns), e.accuracy_m);
            }
        }
    }
    Ok(())
}
