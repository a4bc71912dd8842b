//! Dumps the global start's estimates and the tapped waypoints of public-dataset floors'
//! test walks (eval-floor's split, `--start unknown`, seed 0 unless `SEED=s`) as CSV on
//! stdout, for studying when the localizer may declare a fix:
//!
//!     cargo run --release -p lodestone-labs --example fix_study -- ../shared/data/ilc/site1/F1 … > est.csv
//!
//! Rows `floor,trace,kind,t_s,x_m,y_m,accuracy_m,confidence,fixed`: kind `E` an estimate, `W` a
//! waypoint (accuracy, confidence and fixed empty); `t_s` from the walk's first sample.
//! Settings as `NAME=VALUE` of `PhoneConfig` after the floors (JSON values).
use lodestone_mapping::eval::{FloorEvalOptions, Method, Start, eval_floor};

fn main() -> anyhow::Result<()> {
    let (floors, cfg) = lodestone_labs::study_args()?;
    println!("floor,trace,kind,t_s,x_m,y_m,accuracy_m,confidence,fixed");
    for floor_dir in floors {
        let opts = FloorEvalOptions {
            floor_dir,
            test_every: 5,
            method: Method::Pf,
            start: Start::Unknown,
            threads: 2,
            config: cfg,
        };
        let (r, _) = eval_floor(&opts)?;
        for t in &r.per_trace {
            let s = |ns: i64| (ns - t.t0_ns) as f64 * 1e-9;
            for e in &t.estimates {
                println!(
                    "{},{},E,{:.3},{:.3},{:.3},{:.3},{:.4},{}",
                    r.floor,
                    t.trace,
                    s(e.t_ns),
                    e.x_m,
                    e.y_m,
                    e.accuracy_m,
                    e.confidence,
                    u8::from(e.fixed)
                );
            }
            for w in &t.waypoints {
                println!("{},{},W,{:.3},{:.3},{:.3},,,", r.floor, t.trace, s(w.t_ns), w.x_m, w.y_m);
            }
        }
    }
    Ok(())
}
