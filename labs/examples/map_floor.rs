//! Builds maps from a public-dataset floor's survey traces and scores them on its test traces
//! (the `eval-floor` split), printing timings, bundle size and map accuracy:
//!
//!     cargo run --release -p lodestone-mapping --example map_floor -- ../shared/data/ilc/site1/F1 [linear]
use lodestone_core::bundle::build::MapBuildOptions;
use lodestone_core::bundle::{MapBundle, Provenance};
use lodestone_core::event::SensorEvent;
use lodestone_core::field::scoring::eval_maps;
use lodestone_core::field::survey::Positioning;
use lodestone_mapping::map::print_eval;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).map_or("../shared/data/ilc/site1/F1", |s| s.as_str()));
    let positioning = if args.get(2).map(|s| s.as_str()) == Some("linear") {
        Positioning::Linear
    } else {
        Positioning::Odometry
    };
    let t0 = Instant::now();
    let threads = lodestone_mapping::import::default_threads();
    let (floor, tv, sv) = lodestone_mapping::eval::load_floor_split(&dir, 5, threads)?;
    println!("read {} surveys + {} tests in {:.1} s", sv.len(), tv.len(), t0.elapsed().as_secs_f64());
    let opts = MapBuildOptions { positioning, ..MapBuildOptions::default() };
    let refs: Vec<&[SensorEvent]> = sv.iter().map(|v| v.as_slice()).collect();
    let (wifi, mag, _, report) = lodestone_labs::build_all(&refs, &floor.plan, &opts, threads)?;
    println!("{report:?}");
    let bundle = MapBundle {
        plan: floor.plan.clone(),
        wifi,
        magnetic: mag,
        walkable: None,
        provenance: Provenance::default(),
    };
    let t1 = Instant::now();
    let bytes = bundle.encode();
    println!("bundle {:.2} MB (encode {:.2} s)", bytes.len() as f64 / 1e6, t1.elapsed().as_secs_f64());
    let mut survey_wifi = lodestone_core::field::wifi::WifiSurvey::default();
    let tracks = lodestone_core::bundle::build::position_surveys(
        &refs,
        positioning,
        &lodestone_core::exec::Threads(threads),
        &lodestone_core::exec::Silent,
    );
    for (e, t) in refs.iter().zip(&tracks) {
        if let Some(t) = t {
            survey_wifi.add_log(e, t);
        }
    }
    let trefs: Vec<&[SensorEvent]> = tv.iter().map(|v| v.as_slice()).collect();
    let r = eval_maps(
        &bundle.wifi,
        bundle.magnetic.as_ref(),
        Some(&survey_wifi),
        &trefs,
        &lodestone_core::exec::Threads(threads),
    );
    print_eval(&r);
    println!("{}", serde_json::to_string(&r)?);
    println!("total {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
